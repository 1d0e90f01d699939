import math

import pytest

import numpy as np

from ncsbdd import HoldRange, Network, ParameterError, timing


def paper_net(delay):
    return Network(sampling=0.2, bandwidth=1000, compute=(0.001, 0.01), delay=delay, wait_max=0.1)


def test_paper_section_7_hold_counts():
    a = timing(paper_net((0.05, 0.12)), 27, 13)
    b = timing(paper_net((0.1, 0.24)), 27, 16)
    assert (a.n_min, a.n_max) == (1, 3)
    assert (b.n_min, b.n_max) == (2, 4)
    assert a.send_sc == pytest.approx(0.027) and a.send_ca == pytest.approx(0.013)
    # Delta_max = 27/1000 + 0.01 + 13/1000 + 2*0.1 + 2*0.12
    assert a.delta_max == pytest.approx(0.49)
    assert a.holds == HoldRange(1, 3) == HoldRange.from_timing(a) and b.holds == HoldRange(2, 4)


def test_hold_range_is_the_counts_lo_to_hi():
    h = HoldRange(2, 4)
    assert list(h) == [2, 3, 4] and len(h) == 3 and (h.lo, h.hi) == (2, 4) and str(h) == "2..4"
    assert [n in h for n in range(6)] == [False, False, True, True, True, False]
    assert h.contains(np.arange(6)).tolist() == [False, False, True, True, True, False]
    assert h.offset(np.array([2, 4])).tolist() == [0, 2]
    assert list(HoldRange(1, 1)) == [1] and hash(h) == hash(HoldRange(2, 4))
    with pytest.raises(AttributeError):
        h.lo = 1  # immutable


@pytest.mark.parametrize("lo, hi", [(0, 2), (3, 2), (1.5, 2), (True, 2)])
def test_hold_range_refuses_impossible_bounds(lo, hi):
    with pytest.raises(ParameterError, match="HoldRange"):
        HoldRange(lo, hi)


def test_dropouts_enter_as_equivalent_delay():
    net = Network(0.2, 1000, (0.001, 0.01), (0.05, 0.12), 0.1, dropouts_max=1)
    t = timing(net, 27, 13)
    assert t.t_loss == pytest.approx(0.49)
    assert t.delay_max_equivalent == pytest.approx(0.12 + 0.49 / 2)
    assert t.delta_max == pytest.approx(0.49 + 0.49)
    assert t.n_max == 5  # ceil(0.98 / 0.2)


def test_quotient_near_integer_counts_as_integer():
    # Delta_min = 0.4 exactly in decimal: 0.4/0.2 is 2.0000000000000004 in floating point
    t = timing(Network(0.2, 1e12, (0.0, 0.0), (0.2, 0.2)), 0, 0)
    assert t.n_min == 2


@pytest.mark.parametrize("kwargs,word", [
    (dict(sampling=-0.1, bandwidth=1000), "sampling"),
    (dict(sampling=0.0, bandwidth=1000), "sampling"),
    (dict(sampling=0.2, bandwidth=0), "bandwidth"),
    (dict(sampling=0.2, bandwidth=1000, delay=(0.2, 0.1)), "delay"),
    (dict(sampling=0.2, bandwidth=1000, wait_max=-1), "wait_max"),
    (dict(sampling=0.2, bandwidth=1000, dropouts_max=1.5), "dropouts_max"),
])
def test_impossible_network_parameters(kwargs, word):
    with pytest.raises(ParameterError, match=word):
        Network(**kwargs)


def test_n_min_zero_is_refused():
    with pytest.raises(ParameterError, match="N_min"):
        timing(Network(0.2, 1e30), 0, 0)


@pytest.mark.parametrize("kwargs,word", [
    (dict(sampling=math.inf), "sampling"),
    (dict(sampling=math.nan), "sampling"),
    (dict(bandwidth=math.inf), "bandwidth"),  # an infinite bandwidth is no network model
    (dict(bandwidth=-math.inf), "bandwidth"),
    (dict(compute=(0.001, math.inf)), "compute"),
    (dict(compute=(math.nan, 0.01)), "compute"),
    (dict(delay=(-math.inf, 0.1)), "delay"),
    (dict(delay=(0.05, math.nan)), "delay"),
    (dict(wait_max=math.inf), "wait_max"),
    (dict(wait_max=math.nan), "wait_max"),
    (dict(dropouts_max=math.inf), "dropouts_max"),
    (dict(dropouts_max=math.nan), "dropouts_max"),
    (dict(sampling=None), "sampling"),
])
def test_non_finite_network_parameters_are_refused(kwargs, word):
    args = dict(sampling=0.2, bandwidth=1000, compute=(0.001, 0.01), delay=(0.05, 0.12), wait_max=0.1)
    args.update(kwargs)
    with pytest.raises(ParameterError, match="finite") as err:
        Network(**args)
    assert err.value.parameter.startswith(word)
