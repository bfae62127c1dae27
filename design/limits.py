"""Actuator limits of a scenario: motor-voltage saturation, drive current limiting, anti-windup.

The paper's Theorem 1 assumes an unconstrained actuator: u of (26) is applied
whatever its size (its own Section IV run asks for 26.3 V at t = 0).  A
scenario's optional ``[actuator]`` table states the limits of a real drive:

``u_max = [V1, V2]``
    the voltage each motor can be given: the applied u_i is the commanded one
    clamped to [-V_i, V_i] (in the simulator and in the generated C, one clamp).
``i_max = [A1, A2]``
    the drive's current limit: while |i_ai| is at the limit and the voltage would
    push it further, the drive applies the voltage that holds the current.
``freeze_adaptation = true``
    anti-windup for the adaptive laws: â̇ = 0 while any voltage limit is active
    (the commanded u differs from the applied one).

Examples
--------
>>> from dsclab.design.limits import ActuatorLimits
>>> ActuatorLimits().active
False
>>> lim = ActuatorLimits.from_dict({"u_max": [12, 12], "freeze_adaptation": True})
>>> lim.u_max, lim.i_max, lim.active
((12.0, 12.0), None, True)
>>> ActuatorLimits.from_dict({"u_max": [12, 0]})
Traceback (most recent call last):
...
dsclab.design.errors.ScenarioError: actuator.u_max[1]: expected a positive number, got 0.0
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from .errors import ScenarioError
from .params import check_number
from .toml_input import check_table, check_vector

__all__ = ["ActuatorLimits", "THEOREM_NOTE"]

#: The note every scenario with limits carries: the theory does not cover them.
THEOREM_NOTE = ("Theorem 1 assumes an unconstrained actuator; with actuator limits the "
                "closed loop is outside the paper's guarantee (the run is numeric evidence only)")


def _limit(name: str, value: Any) -> tuple[float, float] | None:
    if value is None:
        return None
    vec = check_vector(f"actuator.{name}", value, 2)
    return tuple(check_number(f"actuator.{name}[{i}]", v, positive=True)
                 for i, v in enumerate(vec))


@dataclass(frozen=True)
class ActuatorLimits:
    """Voltage and current limits of the two motor drives, and the anti-windup switch.

    Examples
    --------
    >>> ActuatorLimits(u_max=(24.0, 24.0)).to_dict()
    {'u_max': [24.0, 24.0]}
    """

    u_max: tuple[float, float] | None = None
    i_max: tuple[float, float] | None = None
    freeze_adaptation: bool = False

    def __post_init__(self):
        object.__setattr__(self, "u_max", _limit("u_max", self.u_max))
        object.__setattr__(self, "i_max", _limit("i_max", self.i_max))
        if not isinstance(self.freeze_adaptation, bool):
            raise ScenarioError("actuator.freeze_adaptation", "true or false",
                                self.freeze_adaptation)
        if self.freeze_adaptation and self.u_max is None:
            raise ScenarioError("actuator.freeze_adaptation", "false without actuator.u_max "
                                "(adaptation is frozen while a voltage limit is active)", True)

    @property
    def active(self) -> bool:
        """Whether any limit is set."""
        return self.u_max is not None or self.i_max is not None

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "ActuatorLimits":
        check_table("actuator", data, {"u_max": False, "i_max": False,
                                       "freeze_adaptation": False})
        return cls(u_max=data.get("u_max"), i_max=data.get("i_max"),
                   freeze_adaptation=data.get("freeze_adaptation", False))

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for name in ("u_max", "i_max"):
            if getattr(self, name) is not None:
                out[name] = list(getattr(self, name))
        if self.freeze_adaptation:
            out["freeze_adaptation"] = True
        return out
