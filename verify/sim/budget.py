"""Work budgets: sizes and times estimated, and refused, before anything is allocated or run.

Every entry point that allocates by the size of the work (a trace of
``steps × rows`` numbers, a sweep of ``runs × steps``, a Morris / Sobol' sample,
the tape of a reverse-mode gradient) first asks this module, which compares an
estimate with the current budget and raises
:class:`~dsclab.design.errors.BudgetError` — one line naming the field or option
that sets the size, the estimate, the budget and the option that raises it —
*before* the first array exists.  Estimates are computed in floating point from
the scenario's numbers, so an absurd request (``duration = 1e12``) is refused
at once, never after an ``np.arange`` of it.

Budgets (the defaults; :func:`limits` changes them for the calls inside it):

- :data:`MAX_MEMORY` = 2 GiB: the arrays one piece of work allocates
  (``--max-memory``);
- :data:`MAX_RUNS` = 100 000: the runs of one study (sweep, Monte Carlo,
  Morris / Sobol' sample) (``--max-runs``);
- :data:`MAX_SECONDS` = 1 hour: the estimated wall time of one piece of work,
  from :data:`SECONDS_PER_STEP` (``--max-time``).

The command line sets the budget once, around the whole command, with
:func:`limits`; library callers may do the same.  The budget is held in a
:class:`contextvars.ContextVar`, so it is local to the thread / task that set it.

Examples
--------
>>> current().max_runs == MAX_RUNS
True
>>> with limits(max_runs=10):
...     check_runs(11, field="--vary")
Traceback (most recent call last):
...
dsclab.design.errors.BudgetError: --vary: expected at most 10 runs, got 11 runs; --max-runs raises the budget
>>> parse_size("512M"), format_bytes(3 * 2**30)
(536870912, '3 GiB')
"""

from __future__ import annotations

import contextvars
import math
import re
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Iterator

from ...design.errors import BudgetError, ScenarioError
from ...design.functions import N_X, N_Y
from ...design.scenario import MAX_STEPS

__all__ = ["MAX_MEMORY", "MAX_RUNS", "MAX_SECONDS", "MAX_STEPS", "SECONDS_PER_STEP", "STEP_FIELD",
           "TRACE_ROWS", "Budget", "current", "limits", "parse_size", "parse_seconds",
           "format_bytes", "format_seconds", "n_steps", "check_memory", "check_runs",
           "check_seconds", "check_trace", "check_study", "check_gradient", "check_window"]

#: Default memory budget of one piece of work (bytes): 2 GiB.
MAX_MEMORY = 2 * 2**30
#: Default number of runs of one study (sweep, Monte Carlo, global sensitivity sample).
MAX_RUNS = 100_000
#: Default estimated wall time of one piece of work (s): one hour.
MAX_SECONDS = 3600.0
#: Measured order of the cost of one integration step (s): ``simulate`` with compiled RK4
#: (~6 µs), with compiled Euler (half of RK4: 1.8–2.3 µs against 3.6–3.9 µs for RK4,
#: the 60 s paper run at 1 ms on 2 cores, disturbance on or off), with cvodes (~1 ms per
#: output step with the held disturbance on, which restarts it at every hold: ~0.8 ms
#: measured on 2 cores), and one step of the batched runner of sweeps and studies.
SECONDS_PER_STEP = {"rk4": 6e-6, "euler": 3e-6, "adaptive": 6e-6, "cvodes": 1e-3,
                    "batch": 1e-6}
#: Rows of numbers a trace holds per sample: 18 closed-loop states, 17 outputs, the time
#: and the two disturbance torques (:func:`dsclab.verify.sim.simulation.simulate`).
TRACE_ROWS = N_X + N_Y + 3

_UNITS = {"": 1, "b": 1, "k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}
_SIZE = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:e[+-]?[0-9]+)?)\s*([kmgt]?)(i?b)?\s*$", re.I)
_TIME = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:e[+-]?[0-9]+)?)\s*(s|m|min|h)?\s*$", re.I)


@dataclass(frozen=True)
class Budget:
    """The budgets in force: bytes, runs and seconds of one piece of work.

    Examples
    --------
    >>> Budget().max_memory == MAX_MEMORY
    True
    """

    max_memory: int = MAX_MEMORY
    max_runs: int = MAX_RUNS
    max_seconds: float = MAX_SECONDS


_BUDGET: contextvars.ContextVar[Budget] = contextvars.ContextVar("dsclab_budget", default=Budget())


def current() -> Budget:
    """The budget in force here (the defaults outside any :func:`limits`).

    Examples
    --------
    >>> current().max_seconds
    3600.0
    """
    return _BUDGET.get()


@contextmanager
def limits(*, max_memory: int | None = None, max_runs: int | None = None,
           max_seconds: float | None = None) -> Iterator[Budget]:
    """Set the budgets for the library calls inside the ``with`` block (None: keep).

    Parameters
    ----------
    max_memory
        Bytes one piece of work may allocate (:data:`MAX_MEMORY`).
    max_runs
        Runs one study may have (:data:`MAX_RUNS`).
    max_seconds
        Estimated wall time one piece of work may take (:data:`MAX_SECONDS`).

    Raises
    ------
    ScenarioError
        For a budget that is not a positive number.

    Examples
    --------
    >>> with limits(max_memory=2**20) as b:
    ...     b.max_memory, current().max_runs == MAX_RUNS
    (1048576, True)
    >>> current().max_memory == MAX_MEMORY
    True
    """
    old = _BUDGET.get()
    new = Budget(
        max_memory=old.max_memory if max_memory is None else _positive("max_memory", max_memory, int),
        max_runs=old.max_runs if max_runs is None else _positive("max_runs", max_runs, int),
        max_seconds=(old.max_seconds if max_seconds is None
                     else _positive("max_seconds", max_seconds, float)))
    token = _BUDGET.set(new)
    try:
        yield new
    finally:
        _BUDGET.reset(token)


def _positive(name: str, value, kind: type):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
            math.isfinite(value) and value > 0):
        raise ScenarioError(name, "a positive number", value)
    return kind(value)


# --------------------------------------------------------------------------------------
# parsing and formatting
# --------------------------------------------------------------------------------------

def parse_size(text: str) -> int:
    """Bytes of a size such as ``2G``, ``512M``, ``1.5GiB``, ``64k`` or ``1000000`` (powers of 1024).

    Raises
    ------
    ValueError
        One line, ``expected a size ..., got 'TEXT'``.

    Examples
    --------
    >>> parse_size("2G"), parse_size("1.5 GiB"), parse_size("4096")
    (2147483648, 1610612736, 4096)
    >>> parse_size("lots")
    Traceback (most recent call last):
    ...
    ValueError: expected a size such as 2G, 512M or a number of bytes, got 'lots'
    """
    m = _SIZE.match(str(text))
    value = float(m.group(1)) * _UNITS[m.group(2).lower()] if m else math.nan
    if not (math.isfinite(value) and 1 <= value <= 2**62):
        raise ValueError(f"expected a size such as 2G, 512M or a number of bytes, got {text!r}")
    return int(value)


def parse_seconds(text: str) -> float:
    """Seconds of a duration such as ``90``, ``90s``, ``30m`` or ``2h``.

    Examples
    --------
    >>> parse_seconds("30m"), parse_seconds("2h"), parse_seconds("45")
    (1800.0, 7200.0, 45.0)
    >>> parse_seconds("-1")
    Traceback (most recent call last):
    ...
    ValueError: expected a duration such as 90s, 30m or 2h, got '-1'
    """
    m = _TIME.match(str(text))
    scale = {"": 1.0, "s": 1.0, "m": 60.0, "min": 60.0, "h": 3600.0}
    value = float(m.group(1)) * scale[(m.group(2) or "").lower()] if m else math.nan
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"expected a duration such as 90s, 30m or 2h, got {text!r}")
    return value


def format_bytes(n: float) -> str:
    """``'2 GiB'``-style text of a byte count (powers of 1024, three significant digits).

    Examples
    --------
    >>> format_bytes(512), format_bytes(1.5 * 2**20), format_bytes(1e30)
    ('512 B', '1.5 MiB', '9.09e+17 TiB')
    """
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.3g} B"


def format_seconds(s: float) -> str:
    """``'about 3 h'``-style text of an estimated duration.

    Examples
    --------
    >>> format_seconds(30), format_seconds(5400), format_seconds(3e7)
    ('about 30 s', 'about 1.5 h', 'about 347 days')
    """
    for unit, size in (("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if s >= size:
            return f"about {s / size:.3g} {unit}"
    return f"about {s:.3g} s"


# --------------------------------------------------------------------------------------
# checks
# --------------------------------------------------------------------------------------

def n_steps(duration: float, dt: float, *, field: str = "simulation.dt") -> int:
    """round(duration / dt), refused (one line naming ``field``) above :data:`MAX_STEPS`.

    Examples
    --------
    >>> n_steps(60.0, 1e-3)
    60000
    >>> n_steps(1e300, 1e-300)
    Traceback (most recent call last):
    ...
    dsclab.design.errors.ScenarioError: simulation.dt: expected a step giving at most 2**53 steps over the duration 1e+300 s, got 1e-300
    """
    steps = float(duration) / float(dt)
    if not (math.isfinite(steps) and steps <= MAX_STEPS):
        raise ScenarioError(field, f"a step giving at most 2**53 steps over the duration "
                                   f"{duration:g} s", dt)
    return int(round(steps))


def check_memory(nbytes: float, *, field: str, what: str, detail: str = "") -> float:
    """Refuse ``nbytes`` (the estimate of ``what``) above the memory budget.

    Examples
    --------
    >>> with limits(max_memory=2**30):
    ...     check_memory(3 * 2**30, field="--n", what="the samples")
    Traceback (most recent call last):
    ...
    dsclab.design.errors.BudgetError: --n: expected the samples of at most 1 GiB, got 3 GiB; --max-memory raises the budget
    """
    budget = current().max_memory
    if not nbytes <= budget:   # NaN is refused too
        raise BudgetError(field, f"{what} of at most {format_bytes(budget)}",
                          format_bytes(nbytes) + (f" ({detail})" if detail else ""),
                          raise_with="--max-memory")
    return nbytes


def check_runs(runs: float, *, field: str, detail: str = "") -> int:
    """Refuse a study of more than the budget of runs (before any run is listed).

    Examples
    --------
    >>> check_runs(200, field="--n")
    200
    """
    budget = current().max_runs
    if not runs <= budget:
        raise BudgetError(field, f"at most {budget} runs",
                          f"{_g(runs)} runs" + (f" ({detail})" if detail else ""),
                          raise_with="--max-runs")
    return int(runs)


def _g(x) -> str:
    """``'{:.4g}'`` of a count that may be an integer beyond the float range."""
    try:
        return f"{float(x):.4g}"
    except OverflowError:
        return f"more than 1e308 ({len(str(abs(int(x))))} digits)"


def check_seconds(seconds: float, *, field: str, detail: str = "") -> float:
    """Refuse work estimated to take longer than the time budget.

    Examples
    --------
    >>> check_seconds(7200, field="--vary", detail="1e+05 runs x 6e+04 steps")
    Traceback (most recent call last):
    ...
    dsclab.design.errors.BudgetError: --vary: expected at most about 1 h of work, got about 2 h (1e+05 runs x 6e+04 steps); --max-time raises the budget
    """
    budget = current().max_seconds
    if not seconds <= budget:
        raise BudgetError(field, f"at most {format_seconds(budget)} of work",
                          format_seconds(seconds) + (f" ({detail})" if detail else ""),
                          raise_with="--max-time")
    return seconds


#: How budget errors name what sets the steps of one run.
STEP_FIELD = "simulation.dt/duration (--dt, --duration)"


def _check_noise(scenario, parallel: int) -> None:
    """The table of noise draws: 2 torques x 8 B per hold interval (``disturbance.hold``)."""
    dist = scenario.disturbance
    if dist.kind == "none" or dist.variance == 0.0:
        return
    draws = scenario.simulation.duration / dist.hold + 1.0
    check_memory(max(1, parallel) * draws * 16.0, field="disturbance.hold, simulation.duration (--duration)",
                 what="the table of noise draws",
                 detail=f"{max(1, parallel)} x {draws:.3g} holds x 2 torques x 8 B")


def check_trace(scenario) -> int:
    """Refuse a single run whose trace (or time) exceeds the budget; returns its steps.

    The trace holds :data:`TRACE_ROWS` numbers of 8 bytes per sample; the time
    is ``steps × SECONDS_PER_STEP[integrator]``.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> s = Scenario.load('paper')
    >>> check_trace(s)
    60000
    >>> import dataclasses   # a schedule held after its end covers any duration
    >>> held = s.replace(reference=dataclasses.replace(s.reference, hold_last=True))
    >>> check_trace(held.with_simulation(duration=1e12))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    dsclab.design.errors.BudgetError: simulation.dt/duration (--dt, --duration): expected a trace of at most 2 GiB, got 2.76e+05 TiB...
    """
    opts = scenario.simulation
    steps = n_steps(opts.duration, opts.dt, field=STEP_FIELD)
    check_memory((steps + 1.0) * TRACE_ROWS * 8, field=STEP_FIELD, what="a trace",
                 detail=f"{steps + 1:.3g} samples x {TRACE_ROWS} rows x 8 B")
    _check_noise(scenario, 1)
    name = opts.resolved(noise=scenario.disturbance.active)
    cost = SECONDS_PER_STEP.get(name, SECONDS_PER_STEP["rk4"])
    check_seconds(steps * cost, field=STEP_FIELD,
                  detail=f"{steps:.3g} steps x {cost:g} s with {name}")
    return steps


def check_study(scenario, runs: float, *, field: str, workers: int = 1,
                parallel: int = 1, rows: float = 3.0, detail: str = "") -> int:
    """Refuse a study (sweep, Monte Carlo, sample) of ``runs`` runs of ``scenario`` over budget.

    Checks, in this order: the number of runs, the memory of the inputs of
    ``parallel`` runs held at once (``rows`` numbers per step each: the time and
    the two disturbance torques), and the estimated time of ``runs × steps``
    batched steps spread over ``workers``.  Returns the steps of one run.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> check_study(Scenario.load('paper'), 300, field="--vary")
    60000
    >>> check_study(Scenario.load('paper'), 1e9, field="--vary")
    Traceback (most recent call last):
    ...
    dsclab.design.errors.BudgetError: --vary: expected at most 100000 runs, got 1e+09 runs; --max-runs raises the budget
    """
    check_runs(runs, field=field, detail=detail)
    opts = scenario.simulation
    steps = n_steps(opts.duration, opts.dt, field=STEP_FIELD)
    check_memory(max(1, parallel) * rows * 8.0 * (steps + 1), field=STEP_FIELD,
                 what="the inputs of the runs held at once",
                 detail=f"{max(1, parallel)} runs x {steps + 1:.3g} samples x {rows:g} rows x 8 B")
    _check_noise(scenario, parallel)
    cost = SECONDS_PER_STEP["batch"]
    check_seconds(runs * steps * cost / max(1, workers), field=field,
                  detail=f"{runs:.3g} runs x {steps:.3g} steps x {cost:g} s"
                         + (f" / {workers} workers" if workers > 1 else ""))
    return steps


def check_gradient(scenario, *, blocks: int = 1) -> int:
    """Refuse a reverse-mode gradient through a run whose tape would exceed the memory budget.

    The forward pass keeps the 18 states before every step (the checkpoints), the
    reverse pass one chunk's 3 rows of inputs at a time and, per block of adjoint
    directions, about 3.2 MB of buffers (measured 16.2 MB for the paper's 60 s with
    2 blocks; this estimate gives 16.5 MB).  Returns the steps of the run.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> check_gradient(Scenario.load('paper'), blocks=2)
    60000
    """
    opts = scenario.simulation
    steps = n_steps(opts.duration, opts.dt, field=STEP_FIELD)
    rows = 18 + 3                     # checkpoints (state before every step) + E's slices
    per_block = 400_000               # doubles: one reverse chunk's buffers (K <= 1000 steps)
    check_memory(8.0 * (rows * (steps + 1) + per_block * max(1, blocks)), field=STEP_FIELD,
                 what="the gradient's tape",
                 detail=f"{steps + 1:.3g} samples x {rows} rows x 8 B of checkpoints, plus "
                        f"{max(1, blocks)} blocks x {8 * per_block / 1e6:.1f} MB of reverse "
                        "buffers")
    check_seconds(steps * SECONDS_PER_STEP["batch"] * 10 * max(1, blocks), field=STEP_FIELD,
                  detail=f"{steps:.3g} steps, forward and reverse")
    return steps


def check_window(duration: float, t0: float, dt: float, *, field: str = "t0") -> float:
    """Refuse an empty metric window [t0, duration] (fewer than 2 samples); returns ``t0``.

    Examples
    --------
    >>> check_window(60.0, 20.0, 1e-3)
    20.0
    >>> check_window(5.0, 8.0, 1e-3, field="--t0")
    Traceback (most recent call last):
    ...
    dsclab.design.errors.ScenarioError: --t0: expected less than the duration 5 s by at least one step (the rms window [t0, T] must hold 2 samples), got 8.0
    """
    if not (duration - t0) >= dt:
        raise ScenarioError(field, f"less than the duration {duration:g} s by at least one step "
                                   "(the rms window [t0, T] must hold 2 samples)", t0)
    return t0
