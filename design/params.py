"""Value types for the physical parameters and the gains.

Field order equals the symbol order of :data:`dsclab.symbolic.symbols.PHYSICAL`
and :data:`~dsclab.symbolic.symbols.GAINS`; :meth:`PhysicalParams.vector` and
:meth:`Gains.vector` give the numeric vectors the generated functions take.

Examples
--------
>>> from dsclab.design.params import Gains
>>> g = Gains.paper()
>>> g.k1, g.tau2, len(g.vector())
(3.0, 0.01, 17)
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from typing import Any, Mapping

import numpy as np

from ..symbolic.symbols import GAINS, PHYSICAL
from .errors import ScenarioError

__all__ = ["PhysicalParams", "Gains", "check_number", "paper_name", "GREEK_PREFIXES"]

#: ASCII prefix of a gain's name → the Greek letter the paper writes (``gamma4`` is γ4).
GREEK_PREFIXES = (("gamma", "γ"), ("sigma", "σ"), ("tau", "τ"), ("delta", "δ"))


def paper_name(name: str) -> str:
    """A gain's name as the paper writes it.

    Examples
    --------
    >>> paper_name("gamma4"), paper_name("tau2"), paper_name("k1")
    ('γ4', 'τ2', 'k1')
    """
    for ascii_name, greek in GREEK_PREFIXES:
        if name.startswith(ascii_name):
            return greek + name[len(ascii_name):]
    return name


def check_number(field: str, value: Any, *, positive: bool = False, nonneg: bool = False) -> float:
    """Validate one numeric field and return it as ``float``.

    Raises
    ------
    ScenarioError
        Naming ``field`` when the value is not a finite real number (booleans and
        strings are refused) or violates the sign requirement.

    Examples
    --------
    >>> check_number('gains.k1', 3, positive=True)
    3.0
    >>> check_number('gains.k1', float('nan'))
    Traceback (most recent call last):
    ...
    dsclab.design.errors.ScenarioError: gains.k1: expected a finite number, got nan
    >>> check_number('gains.k1', 10**400)
    Traceback (most recent call last):
    ...
    dsclab.design.errors.ScenarioError: gains.k1: expected a number that fits a float (magnitude below 1.8e308) (an integer of 401 digits)
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        kind = "a positive number" if positive else "a number"
        raise ScenarioError(field, kind, value)
    try:
        value = float(value)
    except OverflowError:   # an integer beyond the float range (about 1.8e308)
        raise ScenarioError(field, "a number that fits a float (magnitude below 1.8e308)",
                            detail=f"an integer of {len(str(abs(value)))} digits") from None
    if not math.isfinite(value):
        raise ScenarioError(field, "a finite number", value)
    if positive and value <= 0:
        raise ScenarioError(field, "a positive number", value)
    if nonneg and value < 0:
        raise ScenarioError(field, "a non-negative number", value)
    return value


class _Params:
    """Shared behaviour: validation from a mapping, vector, dict round trip."""

    _section = ""
    _symbols: tuple = ()

    def __post_init__(self):
        for f in fields(self):
            object.__setattr__(self, f.name, check_number(
                f"{self._section}.{f.name}", getattr(self, f.name), positive=True))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, section: str | None = None):
        """Build from a mapping, refusing unknown and missing fields.

        Examples
        --------
        >>> from dsclab.design.params import Gains
        >>> Gains.from_dict({'k1': 1})
        Traceback (most recent call last):
        ...
        dsclab.design.errors.ScenarioError: gains.k2: expected a positive number (missing)
        """
        section = section or cls._section
        if not isinstance(data, Mapping):
            raise ScenarioError(section, "a table", type(data).__name__)
        names = [f.name for f in fields(cls)]
        for key in data:
            if key not in names:
                raise ScenarioError(f"{section}.{key}", f"one of {', '.join(names)}",
                                    detail="unknown field")
        for name in names:
            if name not in data:
                raise ScenarioError(f"{section}.{name}", "a positive number", detail="missing")
        return cls(**{n: check_number(f"{section}.{n}", data[n], positive=True) for n in names})

    def to_dict(self) -> dict[str, float]:
        """Field name → value, in vector order."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def vector(self) -> np.ndarray:
        """The values in symbol order, as the generated functions take them."""
        return np.array([getattr(self, f.name) for f in fields(self)], dtype=float)

    def replace(self, **changes):
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def symbols(cls) -> tuple:
        """The SymPy symbols, in vector order."""
        return cls._symbols

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """Field names, in vector order."""
        return tuple(f.name for f in fields(cls))


@dataclass(frozen=True)
class PhysicalParams(_Params):
    """Physical parameters of (2)-(5) and the disturbance bounds of Assumption 1 (SI units).

    Examples
    --------
    >>> p = PhysicalParams.paper()
    >>> p.kt1, p.n1
    (0.2613, 62.55)
    """

    R: float
    d: float
    r: float
    m_c: float
    m_w: float
    I_c: float
    I_w: float
    I_m: float
    d11: float
    d22: float
    ra1: float
    ra2: float
    la1: float
    la2: float
    ke1: float
    ke2: float
    kt1: float
    kt2: float
    n1: float
    n2: float
    dm1: float
    dm2: float

    _section = "physical"
    _symbols = PHYSICAL

    @classmethod
    def paper(cls) -> "PhysicalParams":
        """The values of Section IV (as shipped in the paper scenario)."""
        from .scenario import Scenario
        return Scenario.paper().physical


@dataclass(frozen=True)
class Gains(_Params):
    """Controller gains of Section III (k1..k5, γ1..γ4, σ1..σ4, τ2, τ3, δ1, δ2).

    Examples
    --------
    >>> Gains.paper().gamma4
    1e-10
    """

    k1: float
    k2: float
    k3: float
    k4: float
    k5: float
    gamma1: float
    gamma2: float
    gamma3: float
    gamma4: float
    sigma1: float
    sigma2: float
    sigma3: float
    sigma4: float
    tau2: float
    tau3: float
    delta1: float
    delta2: float

    _section = "gains"
    _symbols = GAINS

    @classmethod
    def paper(cls) -> "Gains":
        """The gains of Section IV (as shipped in the paper scenario)."""
        from .scenario import Scenario
        return Scenario.paper().gains

