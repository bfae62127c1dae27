"""Tests of dsclab.verify.studies.refine: batched minimum and transition searches in log space."""

import math

import numpy as np
import pytest
from dsclab.verify.studies.refine import (
    MinimumSearch,
    TransitionSearch,
    local_minima,
    refine,
    refine_minimum,
    refine_transition,
    transitions,
)


def _bowl(xmin, floor=1.0):
    """(ln x - ln xmin)² + floor: unimodal in ln x, minimizer xmin."""
    return lambda v: np.log(np.asarray(v, float) / xmin) ** 2 + floor


class Counter:
    """Wraps an objective; records each batch it is called with."""

    def __init__(self, f):
        self.f, self.batches = f, []

    def __call__(self, v):
        self.batches.append(np.asarray(v, float).copy())
        return self.f(v)


@pytest.mark.parametrize("method, per_round", [("parabolic", 3), ("bisect", 2)])
@pytest.mark.parametrize("xmin", [3.05, 4.3, 6.0, 9.3])
@pytest.mark.parametrize("rel_tol", [0.05, 0.01])
def test_minimum_is_located_within_the_tolerance_from_a_half_decade_grid(xmin, rel_tol, method,
                                                                          per_round):
    f = Counter(_bowl(xmin))
    m = refine_minimum(f, 3.0 / math.sqrt(10), 3.0, 3.0 * math.sqrt(10), rel_tol=rel_tol,
                       method=method)
    assert m.converged and m.rel_width <= rel_tol * (1 + 1e-12)
    assert m.lo <= xmin <= m.hi                       # the bracket holds the true minimizer
    assert abs(m.x / xmin - 1) <= rel_tol             # hence x is within rel_tol of it
    assert m.error == pytest.approx(float(f.f(m.x)), rel=0, abs=0)
    # batched: every round but the first call (the starting bracket) evaluates ≤ per_round
    assert m.n_evals == sum(b.size for b in f.batches[1:])
    assert all(b.size <= per_round for b in f.batches[1:])
    # the samples are every point seen, and x is their best
    xs, ys = zip(*m.samples)
    assert m.x == xs[int(np.argmin(ys))]


def _skewed(xmin):
    """Smooth, unimodal in ln x, far from a parabola: exp(d) - d with d = 2 ln(x / xmin)."""
    return lambda v: np.exp(2 * np.log(np.asarray(v, float) / xmin)) \
        - 2 * np.log(np.asarray(v, float) / xmin)


def _vee(xmin):
    """|ln x - ln xmin|: a kink, where the parabolic step is poor and the safeguard bisects."""
    return lambda v: np.abs(np.log(np.asarray(v, float) / xmin))


@pytest.mark.parametrize("shape", [_bowl, _skewed, _vee])
@pytest.mark.parametrize("xmin", [3.05, 4.3, 6.0, 9.3, 1.2])
def test_parabolic_steps_locate_every_shape_and_cost_fewer_points_on_smooth_ones(shape, xmin):
    lo, x, hi = 3.0 / math.sqrt(10), 3.0, 3.0 * math.sqrt(10)
    if xmin < 3.0:
        lo, x, hi = 3.0 / 10, 3.0 / math.sqrt(10), 3.0
    par = refine_minimum(shape(xmin), lo, x, hi)
    bis = refine_minimum(shape(xmin), lo, x, hi, method="bisect")
    for m in (par, bis):
        assert m.converged and m.lo <= xmin <= m.hi and m.rel_width <= 0.05 * (1 + 1e-12)
    if shape is _bowl:
        assert par.n_evals <= 7 < bis.n_evals        # 2 bisections, a round of 3: 7 against 10
    else:                                            # the safeguard bounds the cost
        assert par.n_evals <= bis.n_evals + 3


#: γ1 on the paper scenario (seed-mean error, m, from a bisection study): two minima
#: between the grid points 1.58, 5 and 15.8, the lower one near 3.62
_GAMMA1 = ((1.581, 0.2244), (2.812, 0.07178), (3.247, 0.05642), (3.489, 0.05392),
           (3.617, 0.05373), (3.749, 0.05408), (4.33, 0.05806), (5.0, 0.06141),
           (5.774, 0.06157), (6.668, 0.0595), (7.428, 0.05846), (8.891, 0.06162),
           (15.81, 0.0735))


def test_two_minima_in_a_wide_bracket_the_lower_is_found_as_by_bisection():
    u, y = np.log([p[0] for p in _GAMMA1]), np.array([p[1] for p in _GAMMA1])
    f = lambda v: np.interp(np.log(np.asarray(v, float)), u, y)
    par = refine_minimum(f, 1.581, 5.0, 15.81)
    bis = refine_minimum(f, 1.581, 5.0, 15.81, method="bisect")
    for m in (par, bis):
        assert m.lo <= 3.617 <= m.hi and m.converged
    assert par.n_evals <= bis.n_evals      # a kinked (interpolated) curve: no gain, no loss


def test_minimum_next_to_a_failure_converges_onto_the_boundary():
    # the bowl's minimizer (8) lies in the failing region x > 5: the search ends at the edge
    f = lambda v: np.where(np.asarray(v) < 5.0, _bowl(8.0)(v), np.nan)
    m = refine_minimum(f, 1.0, 3.0, 9.0)
    assert m.next_to_failure and m.x < 5.0 <= m.hi and m.hi / m.x <= 1.05


def test_a_failing_hole_inside_the_bracket_does_not_stop_the_search():
    # NaN on (1.9, 2.1): the minimum at 4.3 is still found
    f = lambda v: np.where(np.abs(np.asarray(v) - 2.0) < 0.1, np.nan, _bowl(4.3)(v))
    m = refine_minimum(f, 1.0, 2.5, 10.0)
    assert m.lo <= 4.3 <= m.hi and m.converged and not m.next_to_failure


@pytest.mark.parametrize("per_round", [1, 3])
@pytest.mark.parametrize("ok, fail, edge", [(3.0, 30.0, 7.5), (1.0, 1e-3, 0.02)])
def test_transition_is_located_by_bisection(per_round, ok, fail, edge):
    up = fail > ok
    works = (lambda v: np.asarray(v) < edge) if up else (lambda v: np.asarray(v) > edge)
    f = Counter(lambda v: np.where(works(v), 1.0, np.nan))
    t = refine_transition(f, ok, fail, per_round=per_round)
    assert t.converged and t.rel_width <= 0.05 * (1 + 1e-12)
    assert works(t.x) and not works(t.fail)
    assert min(t.x, t.fail) <= edge <= max(t.x, t.fail)
    assert all(b.size == per_round for b in f.batches[1:])


def test_transition_takes_the_first_failure_from_the_working_end():
    # fails on (5, 6) and above 20: the search from 3 towards 30 stops at the first failure
    f = lambda v: np.where((np.asarray(v) > 20) | ((np.asarray(v) > 5) & (np.asarray(v) < 6)),
                           np.nan, 1.0)
    s = TransitionSearch(3.0, 1.0, 30.0, per_round=9)
    refine([s], f)
    t = s.result()
    assert t.x <= 5.0 < t.fail < 6.0 and t.fail / t.x <= 1.05
    xs = np.array([x for x, _ in t.samples])
    ys = np.array([y for _, y in t.samples])
    between = (xs > 3.0) & (xs < t.x)
    assert np.all(np.isfinite(ys[between]))           # nothing failed before the located x


def test_searches_run_together_one_call_per_round_with_keys():
    calls = []

    def evaluate(values, keys):
        calls.append(list(keys))
        return np.array([_bowl(4.0)(v) if k == "a" else (1.0 if v < 50 else np.nan)
                         for v, k in zip(values, keys)], dtype=float)

    a = MinimumSearch(1.0, 3.0, 9.0, *_bowl(4.0)([1.0, 3.0, 9.0]))
    b = TransitionSearch(10.0, 1.0, 100.0)
    n = refine([a, b], evaluate, keys=["a", "b"])
    assert n == len(calls) and n <= 6
    assert all(set(c) <= {"a", "b"} for c in calls) and {"a", "b"} <= set(calls[0])
    assert a.result().lo <= 4.0 <= a.result().hi
    assert b.result().x < 50.0 <= b.result().fail


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match="lo < x < hi"):
        MinimumSearch(2.0, 1.0, 3.0, 1, 1, 1)
    with pytest.raises(ValueError, match="rel_tol"):
        MinimumSearch(1.0, 2.0, 3.0, 1, 1, 1, rel_tol=0.0)
    with pytest.raises(ValueError, match="method"):
        MinimumSearch(1.0, 2.0, 3.0, 1, 1, 1, method="golden")
    with pytest.raises(ValueError, match="per_round"):
        TransitionSearch(1.0, 1.0, 2.0, per_round=0)
    with pytest.raises(ValueError, match="fails at ok"):
        refine_transition(lambda v: np.full(np.shape(v), np.nan), 1.0, 2.0)
    with pytest.raises(ValueError, match="shape"):
        refine([TransitionSearch(1.0, 1.0, 10.0)], lambda v: np.ones(5))


def test_local_minima_and_transitions_of_a_sampled_curve():
    nan = float("nan")
    assert local_minima([1, 2, 3, 4, 5], [2, 1, 3, 2, nan]) == [1, 3]
    assert local_minima([1, 2, 3, 4], [1, 2, 3, 4]) == []          # minimum at an end
    assert transitions([nan, 1, 1, nan]) == [(1, 0), (2, 3)]
    assert transitions([1, 1, 1]) == []
