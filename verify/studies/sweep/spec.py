"""What a sweep varies: the parameters, their values (:class:`Axis`), the points and the runs.

A sweep varies one or more parameters (:data:`PARAMETERS`: every gain, ``sigma``
for σ1..σ4 together, every physical parameter), each over a set of values
(:func:`parse_axis`: ``lo:hi:n``, ``log:lo:hi:n`` or a list ``1,2,5``), either
one at a time (``oat``: each parameter alone, the others at the scenario's
values) or on the Cartesian product (``grid``), each point with the disturbance
seeds s0, s0+1, …, s0+N−1 (s0 is the scenario's seed; a scenario without
disturbance runs once per point).

Examples
--------
>>> spec = SweepSpec.parse(["k1=1:5:3", "sigma=log:1e-4:1e-2:3"])
>>> spec.mode, [a.name for a in spec.axes], spec.axes[0].values, spec.n_points
('oat', ['k1', 'sigma'], (1.0, 3.0, 5.0), 6)
>>> s = Scenario.load('paper-noise-free').with_simulation(duration=1.0)
>>> runs = sweep_runs(s, spec)
>>> runs[1].varied, runs[1].params, runs[1].gains
('k1', {'k1': 3.0, 'sigma': 0.001}, {'k1': 3.0})
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ....design.errors import ScenarioError
from ....design.params import GREEK_PREFIXES, Gains, PhysicalParams
from ....design.scenario import MAX_SEED, Scenario
from ...sim.budget import check_runs

__all__ = ["SweepError", "DaskMissingError", "SchedulerError", "PARAMETERS", "PARAMETER_UNITS",
           "KEY_METRICS",
           "MODES", "Axis", "SweepSpec", "SweepRun", "parse_axis", "sweep_runs", "seed_values"]

#: Parameters a sweep can vary: the gains, ``sigma`` (σ1..σ4 together), the physical parameters.
PARAMETERS = (*Gains.names(), "sigma", *PhysicalParams.names())
#: Units of the parameters, for axis labels ("SI" where the paper prints none or an odd one:
#: the gains, d11/d22 printed as "m", d_m; "" for a dimensionless number).
PARAMETER_UNITS = {**{g: "SI" for g in Gains.names()}, "tau2": "s", "tau3": "s", "sigma": "SI",
                   "R": "m", "d": "m", "r": "m", "m_c": "kg", "m_w": "kg", "I_c": "kg·m²",
                   "I_w": "kg·m²", "I_m": "kg·m²", "d11": "SI", "d22": "SI", "ra1": "Ω",
                   "ra2": "Ω", "la1": "H", "la2": "H", "ke1": "V·s/rad", "ke2": "V·s/rad",
                   "kt1": "N·m/A", "kt2": "N·m/A", "n1": "", "n2": "", "dm1": "SI", "dm2": "SI"}
#: Metrics drawn in the plots: the rms position error, when it settles, the control energy,
#: the initial voltage spike (whole-run max |u|, at t = 0 on the paper's scenarios) and the
#: peaks of |u| and |i_a| after T0.
KEY_METRICS = ("rms_S11", "settle_time", "energy", "max_u", "max_u_late", "max_ia_late")
#: Sweep modes: one parameter at a time, or the Cartesian product.
MODES = ("oat", "grid")

_GROUPS = {"sigma": ("sigma1", "sigma2", "sigma3", "sigma4")}
_TIME_CONSTANTS = ("tau2", "tau3")
_MAX_VALUES = 100_000


class SweepError(ScenarioError):
    """A sweep option is invalid, or the output directory holds another sweep.

    One line naming the option (``dsclab sweep`` exits with status 2).

    Examples
    --------
    >>> str(SweepError('--vary k1', 'lo <= hi', '5:1:3'))
    "--vary k1: expected lo <= hi, got '5:1:3'"
    """


class DaskMissingError(ImportError):
    """``scheduler`` was given but dask.distributed is not installed."""


class SchedulerError(ConnectionError):
    """The Dask scheduler could not be reached."""


# --------------------------------------------------------------------------------------
# what is varied
# --------------------------------------------------------------------------------------

def _canonical_name(text: str) -> str:
    name = text.strip()
    for ascii_name, greek in GREEK_PREFIXES:
        name = name.replace(greek, ascii_name)
    for prefix in ("gains.", "physical."):
        if name.startswith(prefix):
            name = name[len(prefix):]
    if name not in PARAMETERS:
        raise SweepError("--vary", "a gain (k1..k5, gamma1..gamma4, sigma, sigma1..sigma4, "
                         "tau2, tau3, delta1, delta2) or a physical parameter ("
                         + ", ".join(PhysicalParams.names()) + ")", text.strip(),
                         detail="unknown parameter")
    return name


def _number(field_: str, text: str, spec: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise SweepError(field_, "lo:hi:n, log:lo:hi:n or a list v1,v2,... of numbers", spec,
                         detail=f"{text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise SweepError(field_, "finite values", spec)
    return value


@dataclass(frozen=True)
class Axis:
    """One varied parameter and its values.

    Attributes
    ----------
    name : str
        A name of :data:`PARAMETERS` (``sigma`` sets σ1..σ4 together).
    values : tuple of float
        The values, in the order they are run.
    spec : str
        The specification as given (``"1:5:5"``, ``"log:0.1:10:5"``, ``"1,2,5"``).
    log : bool
        Whether the values are log-spaced (plots use a log axis).

    Examples
    --------
    >>> a = parse_axis("tau2=log:0.001:0.1:3")
    >>> a.values, a.section, a.fields, a.log
    ((0.001, 0.01, 0.1), 'gains', ('tau2',), True)
    >>> a.base(Scenario.load('paper'))
    0.01
    """

    name: str
    values: tuple[float, ...]
    spec: str
    log: bool = False

    @property
    def section(self) -> str:
        """``"gains"`` or ``"physical"``."""
        return "physical" if self.name in PhysicalParams.names() else "gains"

    @property
    def fields(self) -> tuple[str, ...]:
        """The scenario fields this axis sets."""
        return _GROUPS.get(self.name, (self.name,))

    def base(self, scenario: Scenario) -> float:
        """The scenario's value (NaN for ``sigma`` when σ1..σ4 differ)."""
        table = getattr(scenario, self.section)
        vals = {float(getattr(table, f)) for f in self.fields}
        return vals.pop() if len(vals) == 1 else float("nan")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (for ``meta.json``)."""
        return {"name": self.name, "spec": self.spec, "log": self.log,
                "values": list(self.values)}


def parse_axis(text: str) -> Axis:
    """Parse ``NAME=SPEC``: ``lo:hi:n`` (linear), ``log:lo:hi:n`` (geometric) or ``v1,v2,...``.

    Every gain and physical parameter is positive, so every value must be; ``n``
    must be at least 1, ``lo <= hi`` (``lo = hi`` only with ``n = 1``), and a list
    must not repeat a value.

    Raises
    ------
    SweepError
        One line naming the parameter and what is wrong.

    Examples
    --------
    >>> parse_axis("k1=1:5:5").values
    (1.0, 2.0, 3.0, 4.0, 5.0)
    >>> parse_axis("kt1=0.2,0.25,0.3").values
    (0.2, 0.25, 0.3)
    >>> parse_axis("k9=1:2:2")
    Traceback (most recent call last):
    ...
    dsclab.verify.studies.sweep.spec.SweepError: --vary: expected a gain (k1..k5, ...), got 'k9' (unknown ...)
    >>> parse_axis("tau2=0:0.1:3")
    Traceback (most recent call last):
    ...
    dsclab.verify.studies.sweep.spec.SweepError: --vary tau2: expected positive values (tau2 is a time ...
    >>> parse_axis("k1=log:0:1:3")
    Traceback (most recent call last):
    ...
    dsclab.verify.studies.sweep.spec.SweepError: --vary k1: expected lo > 0 for a log spec, got 'log:0:1:3'
    """
    if not isinstance(text, str) or "=" not in text:
        raise SweepError("--vary", "NAME=SPEC (SPEC: lo:hi:n, log:lo:hi:n or v1,v2,...)", text)
    raw_name, spec = text.split("=", 1)
    name = _canonical_name(raw_name)
    spec = spec.strip()
    where = f"--vary {name}"
    parts = spec.split(":")
    log = False
    if parts[0].strip().lower() == "log":
        log = True
        parts = parts[1:]
        if len(parts) != 3:
            raise SweepError(where, "log:lo:hi:n", spec)
    if len(parts) == 3:
        lo, hi = (_number(where, p, spec) for p in parts[:2])
        try:
            n = int(parts[2].strip())
        except ValueError:
            raise SweepError(where, "an integer number of values n in lo:hi:n", spec) from None
        if n < 1:
            raise SweepError(where, "n >= 1 values", spec)
        if n > _MAX_VALUES:
            raise SweepError(where, f"at most {_MAX_VALUES} values", spec)
        if lo > hi:
            raise SweepError(where, "lo <= hi", spec)
        if lo == hi and n > 1:
            raise SweepError(where, "lo < hi (or n = 1)", spec)
        if log and lo <= 0:
            raise SweepError(where, "lo > 0 for a log spec", spec)
        if n == 1:
            values = np.array([lo])
        else:
            values = np.geomspace(lo, hi, n) if log else np.linspace(lo, hi, n)
            values[0], values[-1] = lo, hi      # exact end points
    elif len(parts) == 1 and spec:
        items = [p for p in spec.split(",")]
        if any(not p.strip() for p in items):
            raise SweepError(where, "lo:hi:n, log:lo:hi:n or a list v1,v2,... of numbers",
                             spec)
        values = np.array([_number(where, p, spec) for p in items])
        if len(set(values.tolist())) != values.size:
            raise SweepError(where, "distinct values", spec)
    else:
        raise SweepError(where, "lo:hi:n, log:lo:hi:n or a list v1,v2,... of numbers", spec)
    if np.any(values <= 0):
        what = (f"{name} is a time constant, s" if name in _TIME_CONSTANTS
                else "every gain and physical parameter is positive")
        raise SweepError(where, f"positive values ({what})", spec)
    return Axis(name, tuple(float(v) for v in values), spec, log)


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep varies (:class:`Axis` per parameter) and how (``oat`` or ``grid``).

    Examples
    --------
    >>> g = SweepSpec.parse(["k1=1,2", "k2=1,2,3"], mode="grid")
    >>> g.n_points, g.points()[:2]
    (6, [('grid', {'k1': 1.0, 'k2': 1.0}), ('grid', {'k1': 1.0, 'k2': 2.0})])
    >>> SweepSpec.parse(["sigma=1e-3,1e-2", "sigma2=1e-3,1e-2"])
    Traceback (most recent call last):
    ...
    dsclab.verify.studies.sweep.spec.SweepError: --vary: expected each parameter varied once, got 'sigma2' (...)
    """

    axes: tuple[Axis, ...]
    mode: str = "oat"

    def __post_init__(self):
        if self.mode not in MODES:
            raise SweepError("--mode", "oat or grid", self.mode)
        if not self.axes:
            raise SweepError("--vary", "at least one NAME=SPEC")
        seen: dict[str, str] = {}
        for a in self.axes:
            for f in a.fields:
                if f in seen:
                    other = seen[f]
                    detail = ("given twice" if other == a.name else
                              f"{'sigma' if 'sigma' in (other, a.name) else other} sets "
                              "sigma1..sigma4")
                    raise SweepError("--vary", "each parameter varied once", a.name,
                                     detail=detail)
                seen[f] = a.name

    @classmethod
    def parse(cls, vary: Sequence[str] | str, *, mode: str = "oat") -> "SweepSpec":
        """From ``NAME=SPEC`` strings (:func:`parse_axis`)."""
        items = [vary] if isinstance(vary, str) else list(vary)
        return cls(tuple(parse_axis(v) for v in items), mode)

    @property
    def names(self) -> tuple[str, ...]:
        """The varied parameters, in order (also the parameter columns of results.csv)."""
        return tuple(a.name for a in self.axes)

    @property
    def n_points(self) -> int:
        """Number of parameter points (runs per seed)."""
        if self.mode == "oat":
            return sum(len(a.values) for a in self.axes)
        return math.prod(len(a.values) for a in self.axes)

    def points(self, scenario: Scenario | None = None) -> list[tuple[str, dict[str, float]]]:
        """(varied, {name: value}) per point, in index order.

        One-at-a-time points name the varied parameter and give the others at the
        scenario's values (NaN without a scenario); grid points are ``"grid"``.
        """
        if self.mode == "grid":
            return [("grid", dict(zip(self.names, combo)))
                    for combo in itertools.product(*(a.values for a in self.axes))]
        base = {a.name: (a.base(scenario) if scenario is not None else float("nan"))
                for a in self.axes}
        return [(a.name, {**base, a.name: v}) for a in self.axes for v in a.values]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (for ``meta.json``)."""
        return {"mode": self.mode, "vary": [a.to_dict() for a in self.axes]}

    def describe(self) -> str:
        """A short phrase: ``"3 parameters one at a time (5 values each)"``, ``"5 × 4 grid"``."""
        sizes = [len(a.values) for a in self.axes]
        if self.mode == "grid":
            return (" × ".join(map(str, sizes)) + " grid of " + ", ".join(self.names))
        each = (f"{sizes[0]} values each" if len(set(sizes)) == 1
                else "/".join(map(str, sizes)) + " values")
        n = len(self.axes)
        return (f"{n} parameter{'s' if n > 1 else ''} one at a time ({each}: "
                + ", ".join(self.names[:6]) + (", ..." if n > 6 else "") + ")")


@dataclass(frozen=True)
class SweepRun:
    """One run of a sweep: its index, point, seed and the scenario fields it changes.

    Attributes
    ----------
    index : int
        Stable position in the sweep: ``point * n_seeds + seed number``.
    varied : str
        The varied parameter (one-at-a-time) or ``"grid"``.
    params : dict
        Value of every varied parameter of the sweep at this point.
    seed : int
        Disturbance seed.
    gains, physical : dict
        Field → value set on the scenario.
    """

    index: int
    varied: str
    params: dict[str, float]
    seed: int
    gains: dict[str, float] = field(default_factory=dict)
    physical: dict[str, float] = field(default_factory=dict)

    def scenario(self, base: Scenario) -> Scenario:
        """``base`` with this run's parameters and seed.

        Examples
        --------
        >>> r = sweep_runs(Scenario.load('paper'), SweepSpec.parse("m_c=20,40"), seeds=2)[3]
        >>> r.index, r.seed, r.scenario(Scenario.load('paper')).physical.m_c
        (3, 1, 40.0)
        """
        return _apply(base, self.gains, self.physical, self.seed)

    def task(self) -> tuple:
        """The picklable ``(index, gains, physical, seed)`` sent to a worker."""
        return (self.index, dict(self.gains), dict(self.physical), self.seed)

    def key(self) -> tuple:
        """(varied, parameter values, seed): what a row of results.csv must repeat."""
        return (self.varied, tuple(self.params.values()), self.seed)


def _apply(base: Scenario, gains: dict, physical: dict, seed: int) -> Scenario:
    changes: dict[str, Any] = {}
    if gains:
        changes["gains"] = base.gains.replace(**gains)
    if physical:
        changes["physical"] = base.physical.replace(**physical)
    if seed != base.disturbance.seed:
        changes["disturbance"] = dataclasses.replace(base.disturbance, seed=int(seed))
    return base.replace(**changes) if changes else base


def seed_values(scenario: Scenario, seeds: int = 1) -> tuple[tuple[int, ...], str | None]:
    """The disturbance seeds of each point, and a note when ``seeds`` is ignored.

    Examples
    --------
    >>> seed_values(Scenario.load('paper'), 3)
    ((0, 1, 2), None)
    >>> seed_values(Scenario.load('paper-noise-free'), 3)[1]
    '--seeds 3 ignored: the scenario has no disturbance, so each point runs once'
    """
    if isinstance(seeds, bool) or not isinstance(seeds, (int, np.integer)) or seeds < 1:
        raise SweepError("--seeds", "a positive integer", seeds)
    dist = scenario.disturbance
    s0 = int(dist.seed)
    if dist.active:
        check_runs(seeds, field="--seeds")
        if s0 + int(seeds) - 1 > MAX_SEED:
            raise SweepError("--seeds", f"seeds up to 2**63 - 1 (the scenario's seed is {s0})",
                             int(seeds))
    if dist.kind == "none" or dist.variance == 0.0:
        note = (None if seeds == 1 else
                f"--seeds {seeds} ignored: the scenario has no disturbance, so each point "
                "runs once")
        return (s0,), note
    return tuple(range(s0, s0 + int(seeds))), None


def sweep_runs(scenario: Scenario, spec: SweepSpec, *, seeds: int = 1) -> list[SweepRun]:
    """Every run of the sweep, in index order (points × seeds)."""
    seed_list, _ = seed_values(scenario, seeds)
    runs = []
    for p, (varied, params) in enumerate(spec.points(scenario)):
        changes: dict[str, dict[str, float]] = {"gains": {}, "physical": {}}
        for a in spec.axes:
            if spec.mode == "grid" or a.name == varied:
                for f in a.fields:
                    changes[a.section][f] = params[a.name]
        for j, s in enumerate(seed_list):
            runs.append(SweepRun(p * len(seed_list) + j, varied, dict(params), s,
                                 dict(changes["gains"]), dict(changes["physical"])))
    return runs
