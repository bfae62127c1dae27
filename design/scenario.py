"""Scenarios: physical parameters, gains, reference, initial state, disturbance, run options.

A scenario is a TOML file.  The paper's Section IV ships as ``paper``
(``design/scenarios/paper.toml``); ``paper-noise-free`` is the same with the
disturbance switched off; ``paper-fitted`` (``design/scenarios/paper-fitted.toml``)
is the paper's scenario with the constants the paper does not print inferred
from its figures by ``dsclab fit``.  Every field is validated on load: a missing,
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
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import tomli_w

from .errors import ScenarioError
from .limits import THEOREM_NOTE, ActuatorLimits
from .params import Gains, PhysicalParams, check_number
from .paths import reference_from_dict
from .run_options import (BATCH_INTEGRATORS, INTEGRATORS, MAX_STEPS, ControllerOptions,
                          SimulationOptions)
from .sampling import SAMPLED_NOTE
from .schedule import Schedule
from .toml_input import MAX_DEPTH, MAX_FILE_BYTES, read_toml
from .toml_input import check_choice as _check_choice
from .toml_input import check_table as _check_table
from .toml_input import check_vector as _check_vector

__all__ = ["read_toml", "MAX_FILE_BYTES", "MAX_DEPTH", "MAX_SEED", "Initial", "Disturbance",
           "SimulationOptions", "ControllerOptions", "Scenario", "BUILTIN_SCENARIOS",
           "INTEGRATORS", "BATCH_INTEGRATORS", "MAX_FIGURE_TIME_OFFSET"]

#: Built-in scenario names.
BUILTIN_SCENARIOS = ("paper", "paper-noise-free", "paper-fitted", "figure8", "waypoints")
#: The file of each built-in scenario (``paper-noise-free`` is ``paper`` with the noise off).
_BUILTIN_FILES = {"paper": "paper.toml", "paper-noise-free": "paper.toml",
                  "paper-fitted": "paper-fitted.toml", "figure8": "figure8.toml",
                  "waypoints": "waypoints.toml"}
#: Largest |figure_time_offset| (s) a scenario may declare.
MAX_FIGURE_TIME_OFFSET = 1.0

#: Largest disturbance seed: it must fit a signed 64-bit integer (NumPy, traces, C).
MAX_SEED = 2**63 - 1

_SCENARIO_DIR = Path(__file__).parent / "scenarios"
_DISTURBANCES = ("gaussian", "none")


@dataclass(frozen=True)
class Initial:
    """Initial state: posture, reference pose, wheel velocities, currents, â(0), filters.

    ``x2f`` and ``x3f`` are the DSC filter states x2f(0) of (16) and x3f(0) of
    (23).  ``None`` (the default) starts each filter on its input, as (16) and
    (23) state: x2f(0) = x̄2(0), x3f(0) = x̄3(0).  x̄3 depends on ẋ2f (through
    Φ1), so x̄3(0) is evaluated with the x2f(0) the run starts from: the given
    one, or x̄2(0) (then ẋ2f(0) = 0).  See
    :func:`dsclab.design.initial.initial_state`.

    Examples
    --------
    >>> Initial().robot, Initial().x2f
    ((1.5, 1.5, 1.5707963267948966), None)
    >>> Initial.from_dict({**Initial().to_dict(), "x3f": [0, 0]}).x3f
    (0.0, 0.0)
    >>> "x2f" in Initial().to_dict()
    False
    """

    robot: tuple[float, float, float] = (1.5, 1.5, math.pi / 2)
    reference: tuple[float, float, float] = (2.0, 2.0, 0.0)
    wheel_velocity: tuple[float, float] = (0.0, 0.0)
    current: tuple[float, float] = (0.0, 0.0)
    ahat: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    x2f: tuple[float, float] | None = None
    x3f: tuple[float, float] | None = None

    def __post_init__(self):
        for name in ("x2f", "x3f"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _check_vector(f"initial.{name}", value, 2))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Initial":
        sizes = {"robot": 3, "reference": 3, "wheel_velocity": 2, "current": 2, "ahat": 4}
        _check_table("initial", data, {**{k: True for k in sizes}, "x2f": False, "x3f": False})
        return cls(**{k: _check_vector(f"initial.{k}", data[k], n) for k, n in sizes.items()},
                   **{k: _check_vector(f"initial.{k}", data[k], 2)
                      for k in ("x2f", "x3f") if k in data})

    def to_dict(self) -> dict[str, list[float]]:
        return {f.name: list(getattr(self, f.name)) for f in fields(self)
                if getattr(self, f.name) is not None}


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
    #: Voltage and current limits of the drives (:mod:`dsclab.design.limits`); none by default.
    actuator: ActuatorLimits = field(default_factory=ActuatorLimits)
    #: Time of the simulation minus the time of the paper's figures at the same point (s):
    #: the digitized curve at figure time t is compared with the simulation at
    #: t + figure_time_offset.  Used only when comparing with the digitized curves.
    figure_time_offset: float = 0.0

    def __post_init__(self):
        offset = check_number("figure_time_offset", self.figure_time_offset)
        if abs(offset) > MAX_FIGURE_TIME_OFFSET:
            raise ScenarioError("figure_time_offset", f"a number of seconds in "
                                f"[-{MAX_FIGURE_TIME_OFFSET:g}, {MAX_FIGURE_TIME_OFFSET:g}]",
                                self.figure_time_offset)
        object.__setattr__(self, "figure_time_offset", offset)
        if self.controller.kind == "backstepping":
            for name in ("x2f", "x3f"):
                if getattr(self.initial, name) is not None:
                    raise ScenarioError(f"initial.{name}", 'no value with controller.kind = '
                                        '"backstepping"', detail="not used by the backstepping "
                                        "controller: it has no filters")
        dist = self.disturbance
        if dist.kind != "none" and not self.simulation.duration / dist.hold <= MAX_STEPS:
            raise ScenarioError("disturbance.hold", "a hold giving at most 2**53 noise draws "
                                f"over the duration {self.simulation.duration:g} s", dist.hold)
        self._check_reference_covers()
        self._check_sampled()
        if self.actuator.freeze_adaptation and self.controller.kind == "backstepping":
            raise ScenarioError("actuator.freeze_adaptation", 'false with controller.kind = '
                                '"backstepping" (its virtual controls differentiate the '
                                'adaptation laws)', True)
        if self.controller.kind == "backstepping" and self.simulation.discretization != "continuous":
            raise ScenarioError("simulation.discretization",
                                '"continuous" for controller.kind = "backstepping" (only the DSC '
                                'controller has a sampled-data form)', self.simulation.discretization)

    def _check_reference_covers(self) -> None:
        """A reference that ends before the run does is refused unless it holds its last values."""
        ref, duration = self.reference, self.simulation.duration
        if not getattr(ref, "hold_last", False) and ref.end < duration * (1.0 - 1e-12):
            raise ScenarioError("reference", f"a reference covering the duration {duration:g} s "
                                f"(it ends at {ref.end:g} s)", detail="set reference.hold_last = "
                                "true to hold its last values after the end, or extend it")

    def _check_sampled(self) -> None:
        """A sampled-data controller: a whole number of steps per sample, DSC only."""
        sampled = self.controller.sampled
        if not sampled.enabled:
            return
        ratio = sampled.sample_time / self.simulation.dt
        if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
            raise ScenarioError("controller.sample_time", f"a whole multiple of simulation.dt = "
                                f"{self.simulation.dt:g} s", sampled.sample_time)
        if sampled.sample_time > self.simulation.duration:
            raise ScenarioError("controller.sample_time", f"at most the duration "
                                f"{self.simulation.duration:g} s", sampled.sample_time)
        if self.controller.kind != "dsc":
            raise ScenarioError("controller.sample_time", 'no value with controller.kind = '
                                '"backstepping" (only the DSC controller has a sampled-data form)',
                                sampled.sample_time)

    @property
    def batchable(self) -> bool:
        """Whether the compiled batch runner (sweeps, sensitivities, Monte Carlo) can run it.

        It needs the fixed-step RK4 rollout (``integrator`` rk4 or auto) with the
        continuous controller: no ``simulation.discretization`` and no
        ``controller.sample_time``.

        Examples
        --------
        >>> Scenario.paper().batchable, Scenario.paper().with_simulation(integrator="cvodes").batchable
        (True, False)
        """
        opts = self.simulation
        return (opts.integrator in BATCH_INTEGRATORS and opts.discretization == "continuous"
                and not self.controller.sampled.enabled)

    @property
    def notes(self) -> tuple[str, ...]:
        """What the theory does not cover in this scenario: actuator limits, a sampled-data controller.

        Examples
        --------
        >>> Scenario.paper().notes
        ()
        """
        notes = (THEOREM_NOTE,) if self.actuator.active else ()
        if self.controller.sampled.enabled:
            notes += (SAMPLED_NOTE,)
        return notes

    # -- construction -----------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, base_dir: str | Path | None = None
                  ) -> "Scenario":
        """Validate and build from a parsed TOML document.

        ``base_dir`` is the folder a ``kind = "csv"`` reference's ``file`` is
        relative to (:meth:`from_toml` passes the scenario file's folder).
        """
        _check_table("", data, {
            "name": True, "description": False, "assumptions": False, "physical": True,
            "gains": True, "reference": True, "initial": False, "disturbance": False,
            "simulation": False, "controller": False, "figure_time_offset": False,
            "actuator": False})
        name = data["name"]
        if not isinstance(name, str) or not name:
            raise ScenarioError("name", "a non-empty string", name)
        desc = data.get("description", "")
        if not isinstance(desc, str):
            raise ScenarioError("description", "a string", desc)
        assumptions = data.get("assumptions", [])
        if not isinstance(assumptions, list) or not all(isinstance(a, str) for a in assumptions):
            raise ScenarioError("assumptions", "an array of strings", assumptions)
        reference, initial = reference_from_dict(data["reference"], data.get("initial"),
                                                 base_dir=base_dir)
        return cls(
            name=name, description=desc, assumptions=tuple(assumptions),
            figure_time_offset=data.get("figure_time_offset", 0.0),
            physical=PhysicalParams.from_dict(data["physical"]),
            gains=Gains.from_dict(data["gains"]),
            reference=reference,
            initial=Initial.from_dict(initial) if initial is not None else Initial(),
            actuator=(ActuatorLimits.from_dict(data["actuator"])
                      if "actuator" in data else ActuatorLimits()),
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
        return cls.from_dict(read_toml(path, what="a readable scenario file"),
                             base_dir=Path(path).parent)

    @classmethod
    def load(cls, name_or_path: str | Path) -> "Scenario":
        """A built-in scenario by name (:data:`BUILTIN_SCENARIOS`) or a TOML file by path."""
        if str(name_or_path) in BUILTIN_SCENARIOS:
            text = (_SCENARIO_DIR / _BUILTIN_FILES[str(name_or_path)]).read_text(encoding="utf-8")
            base = cls.from_dict(tomllib.loads(text), base_dir=_SCENARIO_DIR)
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
        if self.figure_time_offset != 0.0:
            out["figure_time_offset"] = self.figure_time_offset
        out.update({
            "physical": self.physical.to_dict(), "gains": self.gains.to_dict(),
            "initial": self.initial.to_dict(), "disturbance": self.disturbance.to_dict(),
            "simulation": self.simulation.to_dict(),
            "controller": self.controller.to_dict(),
            "reference": self.reference.to_dict(),
        })
        if self.actuator.active:
            out["actuator"] = self.actuator.to_dict()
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
        """The same scenario with some controller options changed (validated).

        Switching to ``kind = "backstepping"`` drops ``initial.x2f`` and
        ``initial.x3f``: that controller has no filters, so the baseline of a
        fitted scenario runs from the same plant state.  (A scenario *file* or
        :meth:`replace` that sets them together with backstepping is refused.)

        Examples
        --------
        >>> s = Scenario.paper()
        >>> s = s.replace(initial=dataclasses.replace(s.initial, x3f=(0.0, 0.0)))
        >>> s.with_controller(kind="backstepping").initial.x3f is None
        True
        """
        controller = dataclasses.replace(self.controller, **changes)
        if controller.kind == "backstepping":
            initial = dataclasses.replace(self.initial, x2f=None, x3f=None)
            return self.replace(controller=controller, initial=initial)
        return self.replace(controller=controller)

    def with_simulation(self, **changes) -> "Scenario":
        """The same scenario with some run options changed (validated)."""
        return self.replace(simulation=dataclasses.replace(self.simulation, **changes))
