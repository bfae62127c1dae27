"""Assumption 3 along a path reference: v_r > 0 and |ω_r| ≤ ``omega_max`` over [0, duration].

The controller's design and Theorem 1 need a reference that moves forward
(v_r > 0, Assumption 3) with bounded ω_r.  For a path (x_r(t), y_r(t)) the
flat map gives v_r = √(ẋ_r² + ẏ_r²) ≥ 0, so "v_r ≤ 0" means the path stops
(v_r below :data:`V_ZERO`), where its heading and ω_r are not defined; a
tight curve makes |ω_r| large.  :func:`check_reference` finds both on a dense
grid (step at most :data:`GRID_STEP`, at least :data:`MIN_GRID` points) and
refines each violation's extremum by a bounded scalar minimization
(``scipy.optimize.minimize_scalar``, ``xatol`` 1e-9 s) on the grid cells
around it; the result lists every violation (time, signal, value).

The paper's own speed schedule (``kind = "segments"``) is exempt: it starts
and stops at v_r = 0 (t = 0, 15, 30, 45 s), which
:func:`dsclab.design.assumptions.check_assumption3` reports as a refutation of
Assumption 3 for Section IV; refusing it would refuse the paper.

Examples
--------
>>> from dsclab.design.paths import Lemniscate
>>> check_reference(Lemniscate(a=2.0, period=40.0), 60.0).ok
True
>>> r = check_reference(Lemniscate(a=2.0, period=10.0), 20.0)
>>> r.ok, r.message
(False, 'reference: |omega_r| = 1.993 rad/s at t = 1.42414 s (from t = 0.95 s to 1.96 s) exceeds omega_max = 1 rad/s (8 violations over [0, 20] s; raise reference.omega_max or slow the path)')
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ScenarioError
from .paths import is_path

__all__ = ["Violation", "ReferenceCheck", "check_reference", "PathAssumptionError", "V_ZERO", "GRID_STEP", "MIN_GRID",
           "MAX_VIOLATIONS"]

#: v_r at or below this (m/s) counts as v_r ≤ 0 (the path stops).
V_ZERO = 1e-6
#: Largest grid step of the scan (s).
GRID_STEP = 0.01
#: Fewest grid points of the scan.
MIN_GRID = 2001
#: Most violations listed (the scan stops counting beyond).
MAX_VIOLATIONS = 20


@dataclass(frozen=True)
class Violation:
    """Where the reference leaves Assumption 3: ``signal`` is "v_r" or "omega_r".

    Examples
    --------
    >>> Violation(1.5, "v_r", 0.0).signal
    'v_r'
    """

    t: float
    signal: str
    value: float
    #: The grid times between which the violation holds (s); the extremum ``t`` lies in it.
    t_from: float | None = None
    t_to: float | None = None

    @property
    def when(self) -> str:
        """The "at t = ..." of the message, with the interval it holds over when not an instant."""
        at = f"at t = {self.t:.6g} s"
        if self.t_from is None or self.t_to is None or self.t_to <= self.t_from:
            return at
        return f"{at} (from t = {self.t_from:.6g} s to {self.t_to:.6g} s)"


@dataclass(frozen=True)
class ReferenceCheck:
    """Result of :func:`check_reference`.

    Examples
    --------
    >>> ReferenceCheck((), 60.0, 1.0).message
    'reference: v_r > 0 and |omega_r| <= 1 rad/s over [0, 60] s'
    """

    violations: tuple[Violation, ...]
    duration: float
    omega_max: float
    exempt: bool = False

    @property
    def ok(self) -> bool:
        """No violation (or an exempt speed schedule)."""
        return not self.violations

    @property
    def message(self) -> str:
        """One line: the first violation, or what holds."""
        if self.exempt:
            return ("reference: a speed schedule (kind = \"segments\") is exempt from the path "
                    "check (see the assumption3 check)")
        span = f"over [0, {self.duration:g}] s"
        if not self.violations:
            return f"reference: v_r > 0 and |omega_r| <= {self.omega_max:g} rad/s {span}"
        v = self.violations[0]
        n = len(self.violations)
        count = f"{n}{'+' if n >= MAX_VIOLATIONS else ''} violation{'s' if n != 1 else ''} {span}"
        if v.signal == "v_r":
            return (f"reference: v_r = {v.value:.3g} m/s <= 0 {v.when}: the path stops "
                    f"(Assumption 3 needs v_r > 0; {count})")
        return (f"reference: |omega_r| = {abs(v.value):.4g} rad/s {v.when} exceeds "
                f"omega_max = {self.omega_max:g} rad/s ({count}; raise reference.omega_max or "
                "slow the path)")


class PathAssumptionError(ScenarioError):
    """A path reference fails :func:`check_reference`; the message is its one line.

    Examples
    --------
    >>> from dsclab.design.paths import Lemniscate
    >>> err = PathAssumptionError(check_reference(Lemniscate(a=2.0, period=10.0), 20.0))
    >>> isinstance(err, ValueError), str(err).startswith("reference: |omega_r|")
    (True, True)
    """

    def __init__(self, result: ReferenceCheck, *, hint: str | None = None):
        super().__init__("reference", "a path satisfying Assumption 3")
        self.result = result
        self.args = (result.message + (f" ({hint})" if hint else ""),)

    def __str__(self) -> str:
        return self.args[0]


def check_reference(reference, duration: float, *, omega_max: float | None = None
                    ) -> ReferenceCheck:
    """Assumption 3 along ``reference`` over [0, ``duration``] (module docstring).

    Parameters
    ----------
    reference
        A path reference (:mod:`dsclab.design.paths`); a speed schedule is exempt.
    duration
        End of the interval checked (s).
    omega_max
        Bound on |ω_r| (rad/s); default the reference's ``omega_max``.

    Returns
    -------
    ReferenceCheck
        Violations in time order; each run of violating grid points gives one
        entry at its refined extremum (smallest v_r, largest |ω_r|).

    Examples
    --------
    A lemniscate too fast for the bound:

    >>> from dsclab.design.paths import Lemniscate
    >>> r = check_reference(Lemniscate(a=2.0, period=10.0), 20.0)
    >>> [(round(v.t, 4), v.signal, round(v.value, 4)) for v in r.violations][:2]
    [(1.4241, 'omega_r', -1.9925), (3.5759, 'omega_r', -1.9925)]
    """
    if not is_path(reference):
        return ReferenceCheck((), float(duration), float("nan"), exempt=True)
    omega_max = reference.omega_max if omega_max is None else float(omega_max)
    n = max(MIN_GRID, int(np.ceil(duration / GRID_STEP)) + 1)
    t = np.linspace(0.0, float(duration), n)
    sig = reference.signals(t)
    v, w = sig[1], sig[2]
    found: list[Violation] = []
    for name, bad, score in (("v_r", v <= V_ZERO, lambda s: s[1]),
                             ("omega_r", np.abs(w) > omega_max, lambda s: -abs(s[2]))):
        for i0, i1 in _runs(bad):
            tb, val = _refine(reference, t, i0, i1, score, name)
            found.append(Violation(tb, name, val, float(t[i0]), float(t[i1])))
    found.sort(key=lambda x: x.t)
    return ReferenceCheck(tuple(found[:MAX_VIOLATIONS]), float(duration), omega_max)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) index of each run of True in ``mask``."""
    idx = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    return [(int(a), int(b) - 1) for a, b in zip(idx[::2], idx[1::2])][:MAX_VIOLATIONS]


def _refine(reference, t, i0, i1, score, name) -> tuple[float, float]:
    """The extremum of ``score`` over the run [i0, i1] widened by one grid cell each side."""
    from scipy.optimize import minimize_scalar
    sig = reference.signals(t[i0:i1 + 1])
    k = i0 + int(np.argmin([score(sig[:, j]) for j in range(sig.shape[1])]))
    a, b = t[max(k - 1, 0)], t[min(k + 1, t.size - 1)]
    best_t = float(t[k])
    if b > a:
        res = minimize_scalar(lambda x: score(reference.signals([x])[:, 0]), bounds=(a, b),
                              method="bounded", options={"xatol": 1e-9})
        if score(reference.signals([res.x])[:, 0]) <= score(reference.signals([best_t])[:, 0]):
            best_t = float(res.x)
    s = reference.signals([best_t])[:, 0]
    return best_t, float(s[1] if name == "v_r" else s[2])
