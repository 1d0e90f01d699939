import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from ncsbdd import Box, Grid, ParameterError
from ncsbdd.grid import OUTSIDE


def test_paper_grid_sizes_and_bits():
    x_a = Grid(Box([-math.pi / 3, -1], [math.pi / 3, 1], closed=False), 2e-4)
    x_b = Grid(Box([-1, -1], [1, 1], closed=False), 2e-4)
    u_a, u_b = Grid(Box([-5], [5]), 0.0024), Grid(Box([-5], [5]), 2e-4)
    assert (x_a.size, x_b.size, u_a.size, u_b.size) == (104_710_000, 100_000_000, 4_167, 50_001)
    assert (x_a.bits, x_b.bits, u_a.bits, u_b.bits) == (27, 27, 13, 16)


def test_half_open_and_closed_bounds_at_exact_multiples():
    # 1/2e-4 must count as exactly 5000 despite floating point
    assert Grid(Box([0], [1], closed=True), 2e-4).k_hi[0] == 5000
    assert Grid(Box([0], [1], closed=False), 2e-4).k_hi[0] == 4999
    assert Grid(Box([-0.3], [0.3], closed=False), 0.1).shape == (6,)
    assert Grid(Box([-0.3], [0.3], closed=True), 0.1).shape == (7,)


def test_per_dimension_mu_and_flat_round_trip():
    g = Grid(Box([-1, 0], [1, 2]), [0.5, 0.25])
    assert g.shape == (5, 9)
    k = g.all_k()
    assert np.array_equal(g.flat(k), np.arange(g.size))
    assert np.array_equal(g.unflat(g.flat(k)), k)
    assert g.flat(np.array([[10, 0]]))[0] == -1


@pytest.mark.parametrize("lo,hi,mu", [([1], [0], 0.1), ([0], [1], 0.0), ([0], [1], -1.0), ([0.01], [0.02], 0.1)])
def test_bad_parameters_say_which(lo, hi, mu):
    with pytest.raises(ParameterError) as err:
        Grid(Box(lo, hi), mu)
    assert any(word in str(err.value) for word in ("lo", "mu", "empty"))


@settings(max_examples=200, deadline=None)
@given(st.floats(-50, 50), st.floats(1e-3, 2.0))
def test_quantizer_error_at_most_half_mu(a, mu):
    g = Grid(Box([-100], [100]), mu)
    q = g.points(g.quantize(np.array([[a]])))[0, 0]
    assert abs(q - a) <= mu / 2 * (1 + 1e-9)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.integers(-40, 40), min_size=2, max_size=2), st.floats(0.01, 1.0))
def test_integer_point_round_trip(k, mu):
    g = Grid(Box([-50, -50], [50, 50]), mu)
    k = np.array([k])
    assert np.array_equal(g.quantize(g.points(k)), k)


def test_quantized_outside_is_outside():
    g = Grid(Box([0, 0], [1, 1], closed=False), 0.1)
    assert g.locate(np.array([[0.99, 0.5]]))[0] == -1  # rounds to 1.0, not in [0, 1)
    assert g.locate(np.array([[0.94, 0.5]]))[0] >= 0


@pytest.mark.parametrize("lo,hi,mu,word", [
    ([0], [1], math.inf, "mu"), ([0], [1], math.nan, "mu"), ([0, 0], [1, 1], [0.1, math.nan], "mu"),
    ([-math.inf], [1], 0.1, "lo"), ([0], [math.inf], 0.1, "hi"), ([math.nan], [1], 0.1, "lo"),
])
def test_non_finite_bounds_and_spacings_are_refused(lo, hi, mu, word):
    with pytest.raises(ParameterError, match="finite") as err:
        Grid(Box(lo, hi), mu)
    assert err.value.parameter == word


def test_spacing_beyond_64_bit_coordinates_is_refused():
    with pytest.raises(ParameterError, match="2\\^62"):
        Grid(Box([0], [1]), 1e-300)  # 1/mu is 1e300 grid points
    assert Grid(Box([0], [1]), 1e-17).k_hi[0] >= 10 ** 17  # still fits


def test_non_finite_points_are_outside_silently():
    g = Grid(Box([-1, -1], [1, 1]), 0.5)
    bad = np.array([[np.nan, 0.0], [0.0, np.inf], [-np.inf, -np.inf], [1e300, 0.0], [0.0, -1e19]])
    good = np.array([[0.0, 0.0], [1.0, -1.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's "invalid value encountered in cast" would raise
        located = g.locate(np.vstack([bad, good]))
        k = g.quantize(bad)
    assert located.tolist() == [-1] * len(bad) + [12, 20]  # (2, 2) and (4, 0) of the 5 x 5 grid
    assert np.all((k == OUTSIDE) | (k == 0))  # every coordinate not finite or huge is OUTSIDE
    assert (k == OUTSIDE).any(axis=1).all()


def test_flat_of_far_away_integer_vectors_is_minus_one():
    g = Grid(Box([-1, -1], [1, 1]), 0.5)
    far = np.array([[OUTSIDE, 0], [np.iinfo(np.int64).max, 0], [0, -(2 ** 62)]])
    assert g.flat(far).tolist() == [-1, -1, -1]
