"""Run options of a scenario: which controller runs and how (``[controller]``), and how it is integrated (``[simulation]``).

Split from :mod:`dsclab.design.scenario`, which re-exports every name here.

Examples
--------
>>> from dsclab.design.run_options import ControllerOptions, SimulationOptions
>>> ControllerOptions().kind, SimulationOptions().n_steps
('dsc', 60000)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields
from typing import Any, Mapping

from .errors import ScenarioError
from .params import check_number
from .sampling import SAMPLING_FIELDS, SampledData
from .toml_input import check_choice as _check_choice
from .toml_input import check_table as _check_table
from .toml_input import check_vector as _check_vector

__all__ = ["ControllerOptions", "SimulationOptions", "INTEGRATORS", "BATCH_INTEGRATORS",
           "MAX_STEPS"]

#: Most integration steps duration / dt may give (integers are exact in a float up to here).
MAX_STEPS = 2**53
#: Values of ``simulation.integrator``: "auto" picks "adaptive" or "rk4" (:meth:`SimulationOptions.resolved`).
INTEGRATORS = ("auto", "rk4", "euler", "adaptive", "cvodes")
#: Integrator values under which the compiled RK4 batch runner may run a scenario.
BATCH_INTEGRATORS = ("rk4", "auto")
_INTEGRATORS = INTEGRATORS
_DISCRETIZATIONS = ("continuous", "euler", "rk4")
_CONTROLLER_KINDS = ("dsc", "backstepping")
_ADAPTATIONS = ("sigma", "e-mod", "projection")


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
    #: Sample time, sensors and delay of a sampled-data controller (:mod:`dsclab.design.sampling`).
    sampled: SampledData = field(default_factory=SampledData)

    def __post_init__(self):
        if not isinstance(self.sampled, SampledData):
            raise ScenarioError("controller", "sampling options as a SampledData",
                                type(self.sampled).__name__)
        _check_choice("controller.kind", self.kind, _CONTROLLER_KINDS)
        _check_choice("controller.adaptation", self.adaptation, _ADAPTATIONS)
        for name in ("nu", "ahat_max"):
            value = _check_vector(f"controller.{name}", getattr(self, name), 4)
            for i, v in enumerate(value):
                check_number(f"controller.{name}[{i}]", v, positive=True)
            object.__setattr__(self, name, value)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "ControllerOptions":
        own = [f.name for f in fields(cls) if f.name != "sampled"]
        _check_table("controller", data, {name: False for name in (*own, *SAMPLING_FIELDS)})
        sampled = SampledData(**{k: v for k, v in data.items() if k in SAMPLING_FIELDS})
        return cls(**{k: v for k, v in data.items() if k in own}, sampled=sampled)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "adaptation": self.adaptation, "nu": list(self.nu),
                "ahat_max": list(self.ahat_max), **self.sampled.to_dict()}


@dataclass(frozen=True)
class SimulationOptions:
    """Run options: horizon, step, integrator, controller timing, divergence bound, tolerances.

    ``discretization = "continuous"`` (default) integrates the controller's
    states together with the plant; ``"euler"`` or ``"rk4"`` runs it as the
    sampled-data step of :mod:`dsclab.design.discrete` once per ``dt`` (what
    generated C code does), with the plant integrated by RK4 under a
    zero-order hold of ``u``.

    ``integrator``: ``"rk4"`` (compiled fixed-step RK4 at ``dt``), ``"euler"``
    (compiled explicit Euler at ``dt``, first order: how the paper may have
    integrated, for ``dsclab fit``), ``"adaptive"``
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
