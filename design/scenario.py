"""Scenarios: physical parameters, gains, reference, initial state, disturbance, run options.

A scenario is a TOML file.  The paper's Section IV ships as ``paper``
(``design/scenarios/paper.toml``); ``paper-noise-free`` is the same with the
disturbance switched off.  Every field is validated on load: a missing,
unknown, mistyped, non-finite or out-of-range value raises
:class:`~dsclab.design.errors.ScenarioError` naming the field.

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> s = Scenario.load('paper')
>>> s.gains.k1, s.simulation.dt, s.disturbance.kind
(3.0, 0.001, 'gaussian')
>>> Scenario.load('paper-noise-free').disturbance.kind
'none'
"""

from __future__ import annotations

import dataclasses
import math
import os
import stat
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import tomli_w

from .errors import ScenarioError
from .params import Gains, PhysicalParams, check_number
from .schedule import Schedule

__all__ = ["read_toml", "MAX_FILE_BYTES", "MAX_DEPTH", "MAX_SEED", "Initial", "Disturbance", "SimulationOptions", "ControllerOptions", "Scenario",
           "BUILTIN_SCENARIOS", "INTEGRATORS", "BATCH_INTEGRATORS"]

#: Built-in scenario names.
BUILTIN_SCENARIOS = ("paper", "paper-noise-free")

#: Largest scenario or ranges file :func:`read_toml` reads (bytes): 1 MiB.
MAX_FILE_BYTES = 2**20
#: Deepest nesting of tables and arrays :func:`read_toml` accepts (a scenario needs 4).
MAX_DEPTH = 16
#: Largest disturbance seed: it must fit a signed 64-bit integer (NumPy, traces, C).
MAX_SEED = 2**63 - 1
#: Most integration steps duration / dt may give (integers are exact in a float up to here).
MAX_STEPS = 2**53

_SCENARIO_DIR = Path(__file__).parent / "scenarios"
#: Values of ``simulation.integrator``: "auto" picks "adaptive" or "rk4" (:meth:`SimulationOptions.resolved`).
INTEGRATORS = ("auto", "rk4", "adaptive", "cvodes")
#: Integrator values under which the compiled RK4 batch runner may run a scenario.
BATCH_INTEGRATORS = ("rk4", "auto")
_INTEGRATORS = INTEGRATORS
_DISCRETIZATIONS = ("continuous", "euler", "rk4")
_CONTROLLER_KINDS = ("dsc", "backstepping")
_ADAPTATIONS = ("sigma", "e-mod", "projection")
_DISTURBANCES = ("gaussian", "none")


def _check_table(section: str, data: Any, allowed: Mapping[str, bool]) -> Mapping[str, Any]:
    """Refuse non-tables, unknown keys and missing required keys (allowed: name → required).

    ``section`` is the dotted path of the table ("" for the top level of the file).
    """
    if not isinstance(data, Mapping):
        raise ScenarioError(section or "scenario", "a table", type(data).__name__)
    prefix = f"{section}." if section else ""
    for key in data:
        if key not in allowed:
            raise ScenarioError(f"{prefix}{key}", f"one of {', '.join(allowed)}",
                                detail="unknown field")
    for key, required in allowed.items():
        if required and key not in data:
            raise ScenarioError(f"{prefix}{key}", "a value", detail="missing")
    return data


def _check_vector(fieldname: str, value: Any, n: int) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ScenarioError(fieldname, f"an array of {n} numbers", value)
    return tuple(check_number(f"{fieldname}[{i}]", v) for i, v in enumerate(value))


def _check_choice(fieldname: str, value: Any, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise ScenarioError(fieldname, f"one of {', '.join(repr(c) for c in choices)}", value)
    return value


def read_toml(path: str | Path, *, what: str) -> dict:
    """Parse a TOML file; any fault is a one-line :class:`ScenarioError` naming the file.

    The file is opened in binary and at most :data:`MAX_FILE_BYTES` + 1 bytes are
    read, so a huge file, ``/dev/zero`` or a never-ending pipe is refused at once.
    Refused, each in one line naming ``path``: a missing or unreadable file, a
    directory, more than :data:`MAX_FILE_BYTES` bytes, a NUL byte (a binary
    file), text that is not UTF-8, invalid TOML, an integer literal too long to
    convert, and arrays or inline tables nested deeper than :data:`MAX_DEPTH`
    (the dotted path of the first too-deep value is named).

    Examples
    --------
    >>> read_toml("no-such.toml", what="a readable file")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    dsclab.design.errors.ScenarioError: no-such.toml: expected a readable file (...)
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "bin.toml"
    >>> _ = f.write_bytes(b"name = 'x'" + bytes(1))
    >>> read_toml(f, what="a scenario file")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    dsclab.design.errors.ScenarioError: ...bin.toml: expected a text file (a NUL byte at offset 10: is it binary?)
    """
    path = Path(path)
    where = str(path)
    data = _read_capped(path, what)
    nul = data.find(b"\x00")
    if nul >= 0:
        raise ScenarioError(where, "a text file", detail=f"a NUL byte at offset {nul}: is it binary?")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise ScenarioError(where, "UTF-8 text", detail=f"byte 0x{data[exc.start]:02x} on line "
                                                        f"{line} is not UTF-8") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(where, "valid TOML", detail=str(exc)) from None
    except RecursionError:
        raise ScenarioError(where, f"arrays and tables nested at most {MAX_DEPTH} deep",
                            detail="nested too deep to parse") from None
    except ValueError as exc:   # e.g. an integer literal of more than 4300 digits
        raise ScenarioError(where, "valid TOML", detail=" ".join(str(exc).split())[:200]) from None
    _check_depth(where, doc)
    return doc


def _read_capped(path: Path, what: str) -> bytes:
    """At most MAX_FILE_BYTES bytes of ``path``, else a one-line ScenarioError."""
    where = str(path)
    try:
        # O_NONBLOCK: opening a FIFO without a writer must not hang
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except IsADirectoryError:
        raise ScenarioError(where, what, detail="is a directory") from None
    except OSError as exc:
        raise ScenarioError(where, what, detail=exc.strerror or str(exc)) from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise ScenarioError(where, what, detail="is a directory")
        if stat.S_ISREG(st.st_mode) and st.st_size > MAX_FILE_BYTES:
            raise ScenarioError(where, f"a file of at most {MAX_FILE_BYTES} bytes",
                                detail=f"it has {st.st_size} bytes")
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        with os.fdopen(fd, "rb", closefd=True) as fh:
            fd = -1
            data = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ScenarioError(where, what, detail=exc.strerror or str(exc)) from None
    finally:
        if fd >= 0:
            os.close(fd)
    if len(data) > MAX_FILE_BYTES:
        raise ScenarioError(where, f"a file of at most {MAX_FILE_BYTES} bytes",
                            detail="it is larger (or endless)")
    return data


def _check_depth(where: str, doc: Mapping[str, Any]) -> None:
    """Refuse values nested deeper than MAX_DEPTH (an explicit stack: no recursion)."""
    stack: list[tuple[str, Any, int]] = [("", doc, 0)]
    while stack:
        name, value, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise ScenarioError(f"{where}: {name}", f"arrays and tables nested at most "
                                                    f"{MAX_DEPTH} deep")
        if isinstance(value, Mapping):
            stack += [(f"{name}.{k}" if name else str(k), v, depth + 1) for k, v in value.items()]
        elif isinstance(value, list):
            stack += [(f"{name}[{i}]", v, depth + 1) for i, v in enumerate(value)]


@dataclass(frozen=True)
class Initial:
    """Initial state.  x2f(0) = x̄2(0) and x3f(0) = x̄3(0) always, by (16) and (23).

    Examples
    --------
    >>> Initial().robot
    (1.5, 1.5, 1.5707963267948966)
    """

    robot: tuple[float, float, float] = (1.5, 1.5, math.pi / 2)
    reference: tuple[float, float, float] = (2.0, 2.0, 0.0)
    wheel_velocity: tuple[float, float] = (0.0, 0.0)
    current: tuple[float, float] = (0.0, 0.0)
    ahat: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Initial":
        sizes = {"robot": 3, "reference": 3, "wheel_velocity": 2, "current": 2, "ahat": 4}
        _check_table("initial", data, {k: True for k in sizes})
        return cls(**{k: _check_vector(f"initial.{k}", data[k], n) for k, n in sizes.items()})

    def to_dict(self) -> dict[str, list[float]]:
        return {f.name: list(getattr(self, f.name)) for f in fields(self)}


@dataclass(frozen=True)
class Disturbance:
    """Disturbance torque τ_d: i.i.d. Gaussian per wheel, held constant over each ``hold`` seconds.

    Examples
    --------
    >>> Disturbance().std
    0.7071067811865476
    """

    kind: str = "gaussian"
    variance: float = 0.5
    seed: int = 0
    hold: float = 0.001

    @property
    def std(self) -> float:
        """Standard deviation √variance."""
        return math.sqrt(self.variance)

    @property
    def active(self) -> bool:
        """Whether the run is disturbed at all (a kind other than ``"none"``, variance > 0).

        Examples
        --------
        >>> Disturbance().active, Disturbance(kind="none").active, Disturbance(variance=0.0).active
        (True, False, False)
        """
        return self.kind != "none" and self.variance != 0.0

    def __post_init__(self):
        _check_choice("disturbance.kind", self.kind, _DISTURBANCES)
        object.__setattr__(self, "variance", check_number("disturbance.variance", self.variance,
                                                          nonneg=True))
        seed = self.seed
        if isinstance(seed, np.integer):
            seed = int(seed)
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
            raise ScenarioError("disturbance.seed", "an integer in [0, 2**63 - 1]", seed)
        object.__setattr__(self, "seed", seed)
        object.__setattr__(self, "hold", check_number("disturbance.hold", self.hold,
                                                      positive=True))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Disturbance":
        _check_table("disturbance", data, {"kind": True, "variance": False, "seed": False,
                                           "hold": False})
        return cls(kind=data["kind"], variance=data.get("variance", 0.5),
                   seed=data.get("seed", 0), hold=data.get("hold", 0.001))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def sample(self, t: np.ndarray) -> np.ndarray:
        """τ_d on the time grid ``t`` (2 × len(t)), zero-order held over ``hold``.

        The noise is drawn per hold interval from ``numpy.random.default_rng(seed)``,
        so the same seed gives the same disturbance whatever the integration step.

        Examples
        --------
        >>> import numpy as np
        >>> Disturbance(seed=1).sample(np.arange(4) * 1e-3).shape
        (2, 4)
        """
        t = np.asarray(t, dtype=float)
        if self.kind == "none" or self.variance == 0.0:
            return np.zeros((2, t.size))
        idx = np.floor(t / self.hold + 1e-9).astype(np.int64)
        rng = np.random.default_rng(self.seed)
        table = rng.normal(0.0, self.std, size=(int(idx.max()) + 1, 2)).T
        return table[:, idx]


@dataclass(frozen=True)
class ControllerOptions:
    """Which controller runs and how it adapts.

    ``kind = "dsc"`` is the paper's dynamic-surface controller; ``"backstepping"``
    the same steps and laws with the filters (16), (23) replaced by the exact
    time derivatives of x̄2, x̄3 (:mod:`dsclab.symbolic.backstepping`).
    ``adaptation`` selects the robustifying term of (15), (22), (27) (Remark 6):
    ``"sigma"`` (the paper's σ-modification), ``"e-mod"`` (e-modification with
    constants ``nu``) or ``"projection"`` (estimates kept in [0, ``ahat_max``]).

    Examples
    --------
    >>> ControllerOptions().kind, ControllerOptions().adaptation
    ('dsc', 'sigma')
    """

    kind: str = "dsc"
    adaptation: str = "sigma"
    nu: tuple[float, float, float, float] = (0.001, 0.001, 0.001, 0.001)
    ahat_max: tuple[float, float, float, float] = (100.0, 100.0, 100.0, 100.0)

    def __post_init__(self):
        _check_choice("controller.kind", self.kind, _CONTROLLER_KINDS)
        _check_choice("controller.adaptation", self.adaptation, _ADAPTATIONS)
        for name in ("nu", "ahat_max"):
            value = _check_vector(f"controller.{name}", getattr(self, name), 4)
            for i, v in enumerate(value):
                check_number(f"controller.{name}[{i}]", v, positive=True)
            object.__setattr__(self, name, value)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "ControllerOptions":
        _check_table("controller", data, {f.name: False for f in fields(cls)})
        return cls(**data)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "adaptation": self.adaptation, "nu": list(self.nu),
                "ahat_max": list(self.ahat_max)}


@dataclass(frozen=True)
class SimulationOptions:
    """Run options: horizon, step, integrator, controller timing, divergence bound, tolerances.

    ``discretization = "continuous"`` (default) integrates the controller's
    states together with the plant; ``"euler"`` or ``"rk4"`` runs it as the
    sampled-data step of :mod:`dsclab.design.discrete` once per ``dt`` (what
    generated C code does), with the plant integrated by RK4 under a
    zero-order hold of ``u``.

    ``integrator``: ``"rk4"`` (compiled fixed-step RK4 at ``dt``), ``"adaptive"``
    (compiled Dormand–Prince 5(4) with ``rtol`` / ``atol``, sampled on the ``dt``
    grid by dense output), ``"cvodes"`` (CasADi's implicit BDF, for stiff gain
    sets) or ``"auto"`` (default: :meth:`resolved`).

    Examples
    --------
    >>> SimulationOptions().dt, SimulationOptions().integrator
    (0.001, 'auto')
    """

    duration: float = 60.0
    dt: float = 0.001
    integrator: str = "auto"
    discretization: str = "continuous"
    max_abs: float = 1e6
    rtol: float = 1e-9
    atol: float = 1e-11

    def __post_init__(self):
        for name in ("duration", "dt", "max_abs", "rtol", "atol"):
            object.__setattr__(self, name, check_number(f"simulation.{name}",
                                                        getattr(self, name), positive=True))
        _check_choice("simulation.integrator", self.integrator, _INTEGRATORS)
        _check_choice("simulation.discretization", self.discretization, _DISCRETIZATIONS)
        if self.discretization != "continuous" and self.integrator not in ("rk4", "auto"):
            raise ScenarioError("simulation.discretization",
                                f'continuous with integrator = "{self.integrator}" (a sampled-'
                                'data controller needs the fixed-step rk4 integrator)',
                                self.discretization)
        if self.rtol >= 1.0:
            raise ScenarioError("simulation.rtol", "a relative tolerance below 1", self.rtol)
        if self.dt > self.duration:
            raise ScenarioError("simulation.dt", f"at most the duration {self.duration}", self.dt)
        if not self.duration / self.dt <= MAX_STEPS:   # the step count must be an exact integer
            raise ScenarioError("simulation.dt", f"a step giving at most 2**53 steps over the "
                                                 f"duration {self.duration:g} s", self.dt)

    def resolved(self, *, noise: bool, controller_lib: bool = False) -> str:
        """The integrator that runs: ``"auto"`` becomes ``"adaptive"`` or ``"rk4"``.

        ``"auto"`` is ``"adaptive"`` when the disturbance is off (``noise`` false),
        the controller is continuous and no controller library is used; else
        ``"rk4"``: a disturbance held over every ``dt`` makes the right-hand side
        jump at every sample, so the adaptive integrator would restart at each
        one and take at least one full step per sample.  Other values are
        returned as they are.

        Examples
        --------
        >>> SimulationOptions().resolved(noise=False), SimulationOptions().resolved(noise=True)
        ('adaptive', 'rk4')
        >>> SimulationOptions(integrator="cvodes").resolved(noise=True)
        'cvodes'
        """
        if self.integrator != "auto":
            return self.integrator
        if noise or controller_lib or self.discretization != "continuous":
            return "rk4"
        return "adaptive"

    @property
    def n_steps(self) -> int:
        """Number of integration steps, round(duration / dt)."""
        return int(round(self.duration / self.dt))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "SimulationOptions":
        _check_table("simulation", data, {f.name: False for f in fields(cls)})
        return cls(**data)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Scenario:
    """Everything one closed-loop run needs.

    Examples
    --------
    >>> s = Scenario.paper()
    >>> s.name, len(s.reference.segments)
    ('paper', 7)
    >>> s.replace(simulation=s.simulation.__class__(dt=0.0005)).simulation.n_steps
    120000
    """

    name: str
    physical: PhysicalParams
    gains: Gains
    reference: Schedule
    initial: Initial = field(default_factory=Initial)
    disturbance: Disturbance = field(default_factory=Disturbance)
    simulation: SimulationOptions = field(default_factory=SimulationOptions)
    controller: ControllerOptions = field(default_factory=ControllerOptions)
    description: str = ""
    assumptions: tuple[str, ...] = ()

    def __post_init__(self):
        dist = self.disturbance
        if dist.kind != "none" and not self.simulation.duration / dist.hold <= MAX_STEPS:
            raise ScenarioError("disturbance.hold", "a hold giving at most 2**53 noise draws "
                                f"over the duration {self.simulation.duration:g} s", dist.hold)
        if self.controller.kind == "backstepping" and self.simulation.discretization != "continuous":
            raise ScenarioError("simulation.discretization",
                                '"continuous" for controller.kind = "backstepping" (only the DSC '
                                'controller has a sampled-data form)', self.simulation.discretization)

    # -- construction -----------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Scenario":
        """Validate and build from a parsed TOML document."""
        _check_table("", data, {
            "name": True, "description": False, "assumptions": False, "physical": True,
            "gains": True, "reference": True, "initial": False, "disturbance": False,
            "simulation": False, "controller": False})
        name = data["name"]
        if not isinstance(name, str) or not name:
            raise ScenarioError("name", "a non-empty string", name)
        desc = data.get("description", "")
        if not isinstance(desc, str):
            raise ScenarioError("description", "a string", desc)
        assumptions = data.get("assumptions", [])
        if not isinstance(assumptions, list) or not all(isinstance(a, str) for a in assumptions):
            raise ScenarioError("assumptions", "an array of strings", assumptions)
        ref = _check_table("reference", data["reference"], {"segments": True})
        return cls(
            name=name, description=desc, assumptions=tuple(assumptions),
            physical=PhysicalParams.from_dict(data["physical"]),
            gains=Gains.from_dict(data["gains"]),
            reference=Schedule.from_list(ref["segments"]),
            initial=Initial.from_dict(data["initial"]) if "initial" in data else Initial(),
            disturbance=(Disturbance.from_dict(data["disturbance"])
                         if "disturbance" in data else Disturbance()),
            simulation=(SimulationOptions.from_dict(data["simulation"])
                        if "simulation" in data else SimulationOptions()),
            controller=(ControllerOptions.from_dict(data["controller"])
                        if "controller" in data else ControllerOptions()),
        )

    @classmethod
    def from_toml(cls, path: str | Path) -> "Scenario":
        """Load and validate a scenario file.

        Raises
        ------
        ScenarioError
            For an unreadable file, invalid TOML or any invalid field.
        """
        return cls.from_dict(read_toml(path, what="a readable scenario file"))

    @classmethod
    def load(cls, name_or_path: str | Path) -> "Scenario":
        """A built-in scenario by name (:data:`BUILTIN_SCENARIOS`) or a TOML file by path."""
        if str(name_or_path) in BUILTIN_SCENARIOS:
            text = (_SCENARIO_DIR / "paper.toml").read_text(encoding="utf-8")
            base = cls.from_dict(tomllib.loads(text))
            if str(name_or_path) == "paper-noise-free":
                return base.with_noise(False).replace(name="paper-noise-free")
            return base
        return cls.from_toml(name_or_path)

    @classmethod
    def paper(cls) -> "Scenario":
        """The paper's Section IV scenario."""
        return cls.load("paper")

    # -- output -----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """A TOML-ready document that :meth:`from_dict` reads back to an equal scenario."""
        out: dict[str, Any] = {"name": self.name}
        if self.description:
            out["description"] = self.description
        if self.assumptions:
            out["assumptions"] = list(self.assumptions)
        out.update({
            "physical": self.physical.to_dict(), "gains": self.gains.to_dict(),
            "initial": self.initial.to_dict(), "disturbance": self.disturbance.to_dict(),
            "simulation": self.simulation.to_dict(),
            "controller": self.controller.to_dict(),
            "reference": {"segments": self.reference.to_list()},
        })
        return out

    def to_toml(self, path: str | Path | None = None) -> str:
        """Write (if ``path`` is given) and return the TOML text."""
        text = tomli_w.dumps(self.to_dict())
        if path is not None:
            Path(path).write_text(text, encoding="utf-8")
        return text

    def save(self, path: str | Path, *, force: bool = False) -> Path:
        """Write the scenario as a TOML file that :meth:`load` reads back to an equal scenario.

        Parameters
        ----------
        path
            The file to write (its folder is created if missing).
        force
            Overwrite an existing file; without it an existing file is refused.

        Returns
        -------
        pathlib.Path
            ``path``.

        Raises
        ------
        FileExistsError
            When ``path`` exists and ``force`` is false.
        IsADirectoryError
            When ``path`` is a directory.

        Examples
        --------
        >>> import tempfile, pathlib
        >>> d = pathlib.Path(tempfile.mkdtemp())
        >>> s = Scenario.paper().with_simulation(duration=5.0)
        >>> Scenario.load(s.save(d / "short.toml")) == s
        True
        >>> s.save(d / "short.toml")
        Traceback (most recent call last):
        ...
        FileExistsError: ...short.toml exists (save(..., force=True) overwrites it)
        """
        path = Path(path)
        if path.is_dir():
            raise IsADirectoryError(f"{path} is a directory, not a scenario file")
        if path.exists() and not force:
            raise FileExistsError(f"{path} exists (save(..., force=True) overwrites it)")
        path.parent.mkdir(parents=True, exist_ok=True)
        self.to_toml(path)
        return path

    # -- variants ---------------------------------------------------------------------
    def replace(self, **changes) -> "Scenario":
        """A copy with some top-level fields replaced."""
        return dataclasses.replace(self, **changes)

    def with_noise(self, on: bool, *, seed: int | None = None) -> "Scenario":
        """The same scenario with the disturbance on (Gaussian) or off."""
        dist = dataclasses.replace(self.disturbance, kind="gaussian" if on else "none")
        if seed is not None:
            dist = dataclasses.replace(dist, seed=seed)
        return self.replace(disturbance=dist)

    def with_controller(self, **changes) -> "Scenario":
        """The same scenario with some controller options changed (validated)."""
        return self.replace(controller=dataclasses.replace(self.controller, **changes))

    def with_simulation(self, **changes) -> "Scenario":
        """The same scenario with some run options changed (validated)."""
        return self.replace(simulation=dataclasses.replace(self.simulation, **changes))
