"""Batched refinement of a 1-D objective over a positive parameter, in log space.

A study that says "the error is smallest at x" or "the claim holds up to x"
must locate x, not read it off a coarse grid.  This module does that for an
objective ``f`` of one positive parameter that is expensive but cheap *in
batches* (a batched simulation runner): ``evaluate(values) -> errors`` takes
a whole array of parameter values and returns one error per value, NaN where
the run failed (diverged, saturated: whatever the caller counts as a failure).

Two searches, both in u = ln x:

*minimum* (:class:`MinimumSearch`)
    Starts from a bracket of sampled points ``lo < x < hi`` with f(x) ≤ f(lo),
    f(hi).  The best sampled point and its two sampled neighbours form the
    bracket; the search stops when the best point is within ``rel_tol`` of
    both bracket ends, max(hi/x, x/lo) ≤ 1 + rel_tol: then, if f is unimodal
    in the bracket, x is within ``rel_tol`` of its true minimizer.  Each round
    (``method="parabolic"``, the default) bisects both halves while the
    bracket is wider than a factor 1.5 on a side (a wide bracket may hold two
    minima), then evaluates the vertex of the parabola through the bracket in
    ln x and its two neighbours a step ln(1 + 0.9 rel_tol) away, so a smooth
    minimum is usually located in one or two such rounds (7 points from a
    half-decade grid, against 10 for bisection alone); when the parabola is not
    convex, an end failed, or the last round did not halve the bracket, it
    falls back to the log-midpoints of both halves (Brent's safeguard).
    ``method="bisect"`` always takes the log-midpoints (2 points per round,
    10 points from a half-decade grid to 5 %).  Failed points (NaN) count as
    +∞, so a minimum next to a failure converges onto the failure boundary
    and says so (:attr:`Minimum.next_to_failure`).
*transition* (:class:`TransitionSearch`)
    Between a point that works and one that fails, bisect in ln x (one point
    per round, or ``per_round`` log-evenly spaced points) until the last
    working point ``x`` and the first failing one ``fail`` satisfy
    fail/x ≤ 1 + rel_tol (or x/fail, searching downwards).

:func:`refine` runs any number of searches together: each round collects
the points every unfinished search proposes and calls ``evaluate`` once, so
15 sweeps × (minima + transitions) cost as many calls as the slowest search
has rounds (5 bisections of a transition from a half-decade grid to 5 %).

Examples
--------
A cheap analytic objective, (ln x - ln 4.3)² + 1, from a half-decade grid:

>>> import numpy as np
>>> f = lambda v: (np.log(np.asarray(v) / 4.3)) ** 2 + 1.0
>>> m = refine_minimum(f, 3.0 / np.sqrt(10), 3.0, 3.0 * np.sqrt(10))
>>> abs(m.x / 4.3 - 1) < 0.05, m.lo < 4.3 < m.hi, m.converged
(True, True, True)
>>> m.n_evals, refine_minimum(f, 3.0 / np.sqrt(10), 3.0, 3.0 * np.sqrt(10),
...                           method="bisect").n_evals
(7, 10)

A failure above 7.5 (NaN), found by bisection between 3 and 30:

>>> g = lambda v: np.where(np.asarray(v) < 7.5, 1.0, np.nan)
>>> t = refine_transition(g, 3.0, 30.0)
>>> t.x < 7.5 <= t.fail, t.fail / t.x <= 1.05
(True, True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

__all__ = ["Minimum", "Transition", "MinimumSearch", "TransitionSearch", "local_minima",
           "transitions", "refine", "refine_minimum", "refine_transition", "parabola_vertex",
           "DEFAULT_REL_TOL", "METHODS"]

#: Default relative tolerance in x of a located minimum or transition.
DEFAULT_REL_TOL = 0.05
#: Rounds after which a search gives up (reported as ``converged = False``).
MAX_ROUNDS = 30
#: Steps of :class:`MinimumSearch` (see the module docstring).
METHODS = ("parabolic", "bisect")
#: Spacing of the parabolic step's points, as a fraction of ``ln(1 + rel_tol)``.
_STEP = 0.9
#: The parabolic steps start once max(hi/x, x/lo) is below this (two bisections of a
#: half-decade bracket): a wider bracket may hold two minima, and bisecting both
#: halves first finds the lower one as often as plain bisection does.
_PARABOLIC_FROM = 1.5


def _check(rel_tol: float) -> float:
    rel_tol = float(rel_tol)
    if not (math.isfinite(rel_tol) and rel_tol > 0.0):
        raise ValueError(f"rel_tol: expected a positive number, got {rel_tol!r}")
    return rel_tol


def _lmid(a: float, b: float) -> float:
    return math.sqrt(a * b)


@dataclass
class Minimum:
    """A located minimum: the best sampled point ``x`` inside the bracket ``[lo, hi]``.

    Attributes
    ----------
    x, error
        The best sampled point and its objective.
    lo, hi
        Its sampled neighbours (the bracket).
    n_evals
        Objective evaluations the search added (not counting the starting bracket).
    converged
        max(hi/x, x/lo) ≤ 1 + ``rel_tol``.
    next_to_failure
        A bracket end failed (NaN): the minimum lies on a failure boundary.
    samples
        Every (x, f) the search saw, sorted by x.
    """

    x: float
    error: float
    lo: float
    hi: float
    n_evals: int
    converged: bool
    rel_tol: float
    next_to_failure: bool = False
    samples: list = field(default_factory=list, repr=False)

    @property
    def rel_width(self) -> float:
        """max(hi/x, x/lo) - 1: how far from the true minimizer x can be, relatively."""
        return max(self.hi / self.x, self.x / self.lo) - 1.0


@dataclass
class Transition:
    """A located transition: ``x`` is the last working value before ``fail``.

    ``x`` and ``fail`` may be in either order (a search downwards has
    ``fail < x``).  ``error`` is the objective at ``x``.
    """

    x: float
    fail: float
    error: float
    n_evals: int
    converged: bool
    rel_tol: float
    samples: list = field(default_factory=list, repr=False)

    @property
    def rel_width(self) -> float:
        """max(fail/x, x/fail) - 1."""
        return max(self.fail / self.x, self.x / self.fail) - 1.0


class MinimumSearch:
    """Batched refinement of the bracket ``lo < x < hi`` (see the module docstring).

    ``f_lo``, ``f_x``, ``f_hi`` are the objective at the starting points
    (NaN = failed).  ``method`` is one of :data:`METHODS`.  Use with
    :func:`refine`, or drive by hand with :meth:`propose` / :meth:`update`.

    Examples
    --------
    >>> s = MinimumSearch(1.0, 2.0, 4.0, 3.0, 1.0, 2.0, method="bisect")
    >>> s.propose()
    [1.4142135623730951, 2.8284271247461903]
    >>> [round(v, 4) for v in MinimumSearch(1.0, 1.2, 1.44, 3.0, 1.0, 2.0).propose()]
    [1.237, 1.2926]
    """

    def __init__(self, lo: float, x: float, hi: float, f_lo: float, f_x: float, f_hi: float,
                 *, rel_tol: float = DEFAULT_REL_TOL, max_rounds: int = MAX_ROUNDS,
                 method: str = "parabolic"):
        if not 0.0 < lo < x < hi:
            raise ValueError(f"MinimumSearch: expected 0 < lo < x < hi, got {lo}, {x}, {hi}")
        if method not in METHODS:
            raise ValueError(f"method: expected one of {METHODS}, got {method!r}")
        self.rel_tol = _check(rel_tol)
        self.max_rounds = max_rounds
        self.method = method
        self.rounds = 0
        self.n_evals = 0
        self.samples = {float(lo): float(f_lo), float(x): float(f_x), float(hi): float(f_hi)}
        self._width: list[float] = [math.log(hi / lo)]   # bracket width (ln) before each round
        self._last = self._step = "bisect"                # kind of the last, next round

    def _bracket(self) -> tuple[float, float, float]:
        xs = sorted(self.samples)
        ys = [self.samples[v] for v in xs]
        score = [y if math.isfinite(y) else math.inf for y in ys]
        # the best point, but never an end of the sampled range while an interior one exists
        inner = range(1, len(xs) - 1)
        b = min(inner, key=lambda i: (score[i], i))
        return xs[b - 1], xs[b], xs[b + 1]

    @property
    def done(self) -> bool:
        lo, x, hi = self._bracket()
        return (not math.isfinite(self.samples[x]) or max(hi / x, x / lo) <= 1.0 + self.rel_tol
                or self.rounds >= self.max_rounds)

    def propose(self) -> list[float]:
        """The points of the next round (empty when done)."""
        if self.done:
            return []
        lo, x, hi = self._bracket()
        tol = 1.0 + self.rel_tol
        bisect = [_lmid(a, b) for a, b in ((lo, x), (x, hi)) if b / a > tol]
        if self.method == "bisect" or max(hi / x, x / lo) > _PARABOLIC_FROM:
            return bisect          # both halves explored while the bracket is wide
        self._step = "bisect"
        # Brent's safeguard: a parabolic round must halve the bracket, else bisect once
        if self._last == "parabolic" and self._width[-1] > 0.5 * self._width[-2]:
            return bisect
        ys = [self.samples[v] for v in (lo, x, hi)]
        if not all(math.isfinite(y) for y in ys):
            return bisect
        u = parabola_vertex(*(math.log(v) for v in (lo, x, hi)), *ys)
        if u is None:
            return bisect
        h = _STEP * math.log(tol)
        a, b = math.log(lo), math.log(hi)
        # inside the bracket, at most h/2 from an end (which then serves as a neighbour)
        u = min(max(u, a + 0.5 * h), b - 0.5 * h)
        have = [math.log(v) for v in self.samples]
        out = [math.exp(c) for c in (u - h, u, u + h)
               if a < c < b and min(abs(c - w) for w in have) > 0.5 * h]
        if out:
            self._step = "parabolic"
        return out or bisect

    def update(self, xs: Sequence[float], ys: Sequence[float]) -> None:
        """Record the objective at the proposed points."""
        for v, y in zip(xs, ys):
            self.samples[float(v)] = float(y)
            self.n_evals += 1
        self.rounds += 1
        lo, _, hi = self._bracket()
        self._width.append(math.log(hi / lo))
        self._last = self._step

    def result(self) -> Minimum:
        lo, x, hi = self._bracket()
        tol = 1.0 + self.rel_tol
        return Minimum(x, self.samples[x], lo, hi, self.n_evals,
                       max(hi / x, x / lo) <= tol, self.rel_tol,
                       not (math.isfinite(self.samples[lo]) and math.isfinite(self.samples[hi])),
                       sorted(self.samples.items()))


class TransitionSearch:
    """Batched bisection between a working ``ok`` and a failing ``fail`` (log space).

    ``f_ok`` is the objective at ``ok``.  A point fails when the objective is NaN.

    Examples
    --------
    >>> s = TransitionSearch(1.0, 1.0, 16.0, per_round=3)
    >>> [round(v, 9) for v in s.propose()]
    [2.0, 4.0, 8.0]
    """

    def __init__(self, ok: float, f_ok: float, fail: float, *, rel_tol: float = DEFAULT_REL_TOL,
                 per_round: int = 1, max_rounds: int = MAX_ROUNDS):
        if not (ok > 0.0 and fail > 0.0 and ok != fail):
            raise ValueError(f"TransitionSearch: expected two distinct positive values, "
                             f"got {ok}, {fail}")
        if isinstance(per_round, bool) or not isinstance(per_round, int) or per_round < 1:
            raise ValueError(f"per_round: expected an integer >= 1, got {per_round!r}")
        self.rel_tol = _check(rel_tol)
        self.per_round = per_round
        self.max_rounds = max_rounds
        self.rounds = 0
        self.n_evals = 0
        self.ok, self.f_ok, self.fail = float(ok), float(f_ok), float(fail)
        self.samples = {self.ok: self.f_ok, self.fail: math.nan}

    @property
    def done(self) -> bool:
        r = max(self.fail / self.ok, self.ok / self.fail)
        return r <= 1.0 + self.rel_tol or self.rounds >= self.max_rounds

    def propose(self) -> list[float]:
        if self.done:
            return []
        a, b = math.log(self.ok), math.log(self.fail)
        n = self.per_round
        return [math.exp(a + (b - a) * (i + 1) / (n + 1)) for i in range(n)]

    def update(self, xs: Sequence[float], ys: Sequence[float]) -> None:
        """Record the new points; the bracket becomes (last working, first failing) from ``ok``."""
        pts = sorted(zip(map(float, xs), map(float, ys)),
                     key=lambda p: abs(math.log(p[0] / self.ok)))
        for v, y in pts:
            self.samples[v] = y
            self.n_evals += 1
        for v, y in pts:                   # walk from ok towards fail
            if math.isfinite(y):
                self.ok, self.f_ok = v, y
            else:
                self.fail = v
                break
        self.rounds += 1

    def result(self) -> Transition:
        r = max(self.fail / self.ok, self.ok / self.fail)
        return Transition(self.ok, self.fail, self.f_ok, self.n_evals, r <= 1.0 + self.rel_tol,
                          self.rel_tol, sorted(self.samples.items()))


def parabola_vertex(u0: float, u1: float, u2: float, y0: float, y1: float,
                    y2: float) -> float | None:
    """Abscissa of the vertex of the parabola through three points; None if not convex.

    Examples
    --------
    >>> parabola_vertex(0.0, 1.0, 3.0, 4.0, 1.0, 1.0)
    2.0
    >>> parabola_vertex(0.0, 1.0, 2.0, 1.0, 2.0, 1.0) is None     # a maximum
    True
    """
    d1, d2 = u1 - u0, u1 - u2
    num = d1 * d1 * (y1 - y2) - d2 * d2 * (y1 - y0)
    den = d1 * (y1 - y2) - d2 * (y1 - y0)
    # convex when the second divided difference is positive
    curv = ((y2 - y1) / (u2 - u1) - (y1 - y0) / (u1 - u0)) / (u2 - u0)
    if not (math.isfinite(curv) and curv > 0.0) or den == 0.0:
        return None
    return u1 - 0.5 * num / den


def local_minima(x: Sequence[float], y: Sequence[float]) -> list[int]:
    """Indices of the interior local minima of a sampled curve (NaN = failed = +∞).

    A point is a local minimum when it is finite, no larger than both
    neighbours and smaller than at least one.  The ends of the range are
    never returned (a minimum there cannot be bracketed).

    Examples
    --------
    >>> local_minima([1, 2, 3, 4, 5, 6], [3, 1, 2, 0.5, 0.7, float('nan')])
    [1, 3]
    >>> local_minima([1, 2, 3], [1, 1, 1])
    []
    """
    s = [v if math.isfinite(v) else math.inf for v in map(float, y)]
    return [i for i in range(1, len(s) - 1)
            if math.isfinite(s[i]) and s[i] <= s[i - 1] and s[i] <= s[i + 1]
            and (s[i] < s[i - 1] or s[i] < s[i + 1])]


def transitions(y: Sequence[float]) -> list[tuple[int, int]]:
    """Pairs (working index, failing index) of neighbours where the curve starts or stops failing.

    Examples
    --------
    >>> transitions([float('nan'), 1.0, 2.0, float('nan'), float('nan')])
    [(1, 0), (2, 3)]
    """
    ok = [math.isfinite(float(v)) for v in y]
    out = []
    for i in range(len(ok) - 1):
        if ok[i] and not ok[i + 1]:
            out.append((i, i + 1))
        elif ok[i + 1] and not ok[i]:
            out.append((i + 1, i))
    return out


Search = MinimumSearch | TransitionSearch


def refine(searches: Sequence[Search], evaluate: Callable[..., np.ndarray], *,
           keys: Sequence | None = None) -> int:
    """Run the searches together, one ``evaluate`` call per round; returns the number of calls.

    Parameters
    ----------
    searches
        :class:`MinimumSearch` and :class:`TransitionSearch` objects, updated in place.
    evaluate
        ``evaluate(values) -> errors`` (NaN = failed), one call per round for
        the points of every unfinished search; with ``keys``,
        ``evaluate(values, keys_of_values)``.
    keys
        One label per search (e.g. which parameter it varies), passed along
        with each value so one call can serve searches over different parameters.

    Examples
    --------
    >>> f = lambda v: (np.log(np.asarray(v) / 2.0)) ** 2
    >>> a = MinimumSearch(0.5, 1.0, 8.0, *f([0.5, 1.0, 8.0]))
    >>> b = TransitionSearch(1.0, 0.0, 100.0)
    >>> calls = refine([a, b], lambda v: np.where(np.asarray(v) < 50, f(v), np.nan))
    >>> a.result().converged, b.result().converged, calls
    (True, True, 7)
    """
    calls = 0
    while True:
        todo = [(s, s.propose()) for s in searches]
        todo = [(s, p) for s, p in todo if p]
        if not todo:
            return calls
        xs = np.array([v for _, p in todo for v in p], dtype=float)
        if keys is None:
            ys = np.asarray(evaluate(xs), dtype=float)
        else:
            key_of = {id(s): k for s, k in zip(searches, keys)}
            ys = np.asarray(evaluate(xs, [key_of[id(s)] for s, p in todo for _ in p]),
                            dtype=float)
        if ys.shape != xs.shape:
            raise ValueError(f"refine: evaluate returned shape {ys.shape} for {xs.shape} values")
        calls += 1
        k = 0
        for s, p in todo:
            s.update(p, ys[k:k + len(p)])
            k += len(p)


def refine_minimum(f: Callable[[np.ndarray], np.ndarray], lo: float, x: float, hi: float, *,
                   rel_tol: float = DEFAULT_REL_TOL, method: str = "parabolic") -> Minimum:
    """Locate the minimum of ``f`` bracketed by ``lo < x < hi`` (f evaluates a batch).

    ``method`` is :class:`MinimumSearch`'s.

    Examples
    --------
    >>> m = refine_minimum(lambda v: np.abs(np.log(v)), 0.1, 0.5, 10.0, rel_tol=0.01)
    >>> m.lo <= 1.0 <= m.hi, round(m.x, 1)
    (True, 1.0)
    """
    s = MinimumSearch(lo, x, hi, *np.asarray(f(np.array([lo, x, hi])), dtype=float),
                      rel_tol=rel_tol, method=method)
    refine([s], f)
    return s.result()


def refine_transition(f: Callable[[np.ndarray], np.ndarray], ok: float, fail: float, *,
                      rel_tol: float = DEFAULT_REL_TOL, per_round: int = 1) -> Transition:
    """Locate the last working value between ``ok`` and ``fail`` (f is NaN where it fails).

    Examples
    --------
    >>> t = refine_transition(lambda v: np.where(np.asarray(v) > 0.02, 1.0, np.nan), 1.0, 1e-3,
    ...                       per_round=3)
    >>> t.fail < 0.02 <= t.x, t.x / t.fail <= 1.05, t.n_evals
    (True, True, 12)
    """
    f_ok = float(np.asarray(f(np.array([ok])), dtype=float)[0])
    if not math.isfinite(f_ok):
        raise ValueError(f"refine_transition: f fails at ok = {ok}")
    s = TransitionSearch(ok, f_ok, fail, rel_tol=rel_tol, per_round=per_round)
    refine([s], f)
    return s.result()
