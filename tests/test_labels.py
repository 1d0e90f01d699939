"""Spec labels: distances (the simulation's deviation), kinds, and their saved form."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ncsbdd.errors import SpecError
from ncsbdd.spec import BoxLabel, PointLabel
from ncsbdd.spec.labels import label_from_dict

INF = math.inf


def test_point_label_distance_is_the_inf_norm():
    label = PointLabel((1.0, 2.0))
    points = [[1.0, 2.0], [1.5, 2.0], [0.0, 4.0], [2.0, 1.25], [-2.0, -1.0]]
    np.testing.assert_allclose(label.distance(points), [0.0, 0.5, 2.0, 1.0, 3.0])
    assert label.is_point
    with pytest.raises(SpecError, match="shape"):
        label.distance([[1.0, 2.0, 3.0]])


def test_box_label_distance_is_zero_inside_and_to_the_box_outside():
    label = BoxLabel((0.0, 0.0), (2.0, 1.0))
    points = [[1.0, 0.5], [2.0, 1.0], [3.0, 0.5], [-1.0, -2.0], [2.5, 1.25], [1.0, 1.0 + 1e-12]]
    np.testing.assert_allclose(label.distance(points), [0.0, 0.0, 1.0, 2.0, 0.5, 1e-12], atol=1e-15)
    assert not label.is_point
    half = BoxLabel((-INF, 0.0), (0.0, INF))  # unbounded sides
    np.testing.assert_allclose(half.distance([[-5.0, 7.0], [3.0, -4.0]]), [0.0, 4.0])


def test_inside_an_avoid_box_the_distance_is_to_its_boundary():
    # everywhere but [0, 4] x [0, 2]
    label = BoxLabel((-INF, -INF), (INF, INF), (((0.0, 0.0), (4.0, 2.0)),))
    points = [[1.0, 1.0],    # 1 from the edges x = 0, y = 0, y = 2
              [3.5, 0.5],    # 0.5 from x = 4 and from y = 0
              [2.0, 1.0],    # the centre: 1 from y = 0 and y = 2
              [0.0, 1.0],    # on the boundary
              [-1e-10, 1.0],  # just outside, within the tolerance: excluded, 0 deep
              [5.0, 1.0]]    # outside the avoid box
    np.testing.assert_allclose(label.distance(points), [1.0, 0.5, 1.0, 0.0, 0.0, 0.0])
    # in a finite box: outside the box counts too, whichever is larger
    room = BoxLabel((0.0, 0.0), (10.0, 10.0), (((4.0, 4.0), (6.0, 6.0)),))
    np.testing.assert_allclose(room.distance([[5.0, 5.0], [5.0, 4.5], [12.0, 5.0], [1.0, 1.0]]),
                               [1.0, 0.5, 2.0, 0.0])


def test_labels_round_trip_through_dicts_and_json():
    point = PointLabel((0.5, -1.0))
    assert point.to_dict() == {"point": [0.5, -1.0]}
    box = BoxLabel((-INF, 0.0), (INF, 1.0), (((0.2, 0.2), (0.3, 0.4)),))
    assert box.to_dict() == {"lo": [-INF, 0.0], "hi": [INF, 1.0], "avoid": [[[0.2, 0.2], [0.3, 0.4]]]}
    for label in (point, box, BoxLabel((0.0,), (1.0,))):
        assert label_from_dict(label.to_dict()) == label
        assert label_from_dict(json.loads(json.dumps(label.to_dict()))) == label
    assert label_from_dict({"lo": [0], "hi": [1]}) == BoxLabel((0.0,), (1.0,))  # no avoid boxes
    with pytest.raises(SpecError, match="expected"):
        label_from_dict({"centre": [0.0]})
    with pytest.raises(SpecError, match="exceeds"):
        label_from_dict({"lo": [1.0], "hi": [0.0], "avoid": []})
