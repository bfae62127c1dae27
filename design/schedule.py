"""The reference velocity schedule (v_r, ω_r, v̇_r) of Section IV, as data.

A schedule is a list of contiguous segments; on each,

    v_r = v_offset + v_amplitude · cos(2π t / v_period),
    ω_r = omega_gain · v_r + omega_offset,
    v̇_r = −v_amplitude · (2π / v_period) · sin(2π t / v_period).

This covers every line of the paper's schedule (e.g. 0.25(1 − cos(πt/5)) is
offset 0.25, amplitude −0.25, period 10 s) without evaluating any string.
After the last segment its formula continues.

Examples
--------
>>> from dsclab.design.schedule import Segment, Schedule
>>> s = Schedule((Segment(0, 5, v_offset=0.25, v_amplitude=-0.25, v_period=10),))
>>> [round(v, 6) for v in s.evaluate(5.0)]
[0.5, 0.0, 0.0]
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Mapping, Sequence

import sympy as sp

from ..symbolic.symbols import t as t_sym
from .errors import ScenarioError
from .params import check_number

__all__ = ["Segment", "Schedule"]


@dataclass(frozen=True)
class Segment:
    """One piece of the reference schedule on [t_start, t_end).

    Examples
    --------
    >>> Segment(0, 1, v_offset=0.5).v_amplitude
    0.0
    """

    t_start: float
    t_end: float
    v_offset: float = 0.0
    v_amplitude: float = 0.0
    v_period: float = 0.0
    omega_gain: float = 0.0
    omega_offset: float = 0.0

    def __post_init__(self):
        self._validate("reference.segments")

    def _validate(self, where: str) -> None:
        for f in fields(self):
            val = check_number(f"{where}.{f.name}", getattr(self, f.name))
            object.__setattr__(self, f.name, val)
        if self.t_end <= self.t_start:
            raise ScenarioError(f"{where}.t_end", f"a number greater than t_start = {self.t_start}",
                                self.t_end)
        if self.v_amplitude != 0.0 and self.v_period <= 0.0:
            raise ScenarioError(f"{where}.v_period", "a positive number when v_amplitude != 0",
                                self.v_period)


@dataclass(frozen=True)
class Schedule:
    """Contiguous segments starting at t = 0.

    Examples
    --------
    >>> Schedule.from_list([{'t_start': 0, 't_end': 1, 'v_offset': 0.5}]).segments[0].t_end
    1.0
    """

    segments: tuple[Segment, ...]

    def __post_init__(self):
        if not self.segments:
            raise ScenarioError("reference.segments", "at least one segment")
        if self.segments[0].t_start != 0.0:
            raise ScenarioError("reference.segments[0].t_start", "0", self.segments[0].t_start)
        for i in range(1, len(self.segments)):
            prev, seg = self.segments[i - 1], self.segments[i]
            if seg.t_start != prev.t_end:
                raise ScenarioError(f"reference.segments[{i}].t_start",
                                    f"{prev.t_end} (the previous segment's t_end)", seg.t_start)

    @classmethod
    def from_list(cls, data: Sequence[Mapping[str, Any]]) -> "Schedule":
        """Build from a list of tables (the TOML ``[[reference.segments]]``)."""
        if not isinstance(data, Sequence) or isinstance(data, (str, bytes)):
            raise ScenarioError("reference.segments", "an array of tables", type(data).__name__)
        names = [f.name for f in fields(Segment)]
        segs = []
        for i, item in enumerate(data):
            where = f"reference.segments[{i}]"
            if not isinstance(item, Mapping):
                raise ScenarioError(where, "a table", type(item).__name__)
            for key in item:
                if key not in names:
                    raise ScenarioError(f"{where}.{key}", f"one of {', '.join(names)}",
                                        detail="unknown field")
            for key in ("t_start", "t_end"):
                if key not in item:
                    raise ScenarioError(f"{where}.{key}", "a number", detail="missing")
            seg = object.__new__(Segment)
            for f in fields(Segment):
                object.__setattr__(seg, f.name, item.get(f.name, f.default))
            seg._validate(where)
            segs.append(seg)
        return cls(tuple(segs))

    def to_list(self) -> list[dict[str, float]]:
        """The segments as plain tables (for TOML)."""
        return [{f.name: getattr(s, f.name) for f in fields(Segment)} for s in self.segments]

    def expressions(self) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
        """(v_r, ω_r, v̇_r) as SymPy expressions in ``t`` with piecewise-constant coefficients.

        The segment coefficients (offset, amplitude, angular frequency, ω gain
        and offset) are selected by ``Piecewise`` and the formula of the module
        docstring is written once, so a numeric back end evaluates one cosine
        and one sine per time instead of one per segment.

        Examples
        --------
        >>> s = Schedule.from_list([{'t_start': 0, 't_end': 1, 'v_offset': 0.5}])
        >>> s.expressions()
        (0.500000000000000, 0, 0)
        """
        f = sp.Float

        def select(values):
            if all(v == values[0] for v in values):
                return values[0]
            pieces = [(v, t_sym < s.t_end) for v, s in zip(values[:-1], self.segments[:-1])]
            return sp.Piecewise(*pieces, (values[-1], sp.true))

        segs = self.segments
        offset = select([f(s.v_offset) for s in segs])
        amp = select([f(s.v_amplitude) for s in segs])
        freq = select([2 * sp.pi / f(s.v_period) if s.v_amplitude != 0.0 else sp.Integer(0)
                       for s in segs])
        gain = select([f(s.omega_gain) for s in segs])
        w0 = select([f(s.omega_offset) for s in segs])
        v = offset + amp * sp.cos(freq * t_sym)
        vdot = -amp * freq * sp.sin(freq * t_sym)
        return v, gain * v + w0, vdot

    def evaluate(self, t: float) -> tuple[float, float, float]:
        """(v_r, ω_r, v̇_r) at time ``t``, evaluated from :meth:`expressions`.

        Examples
        --------
        >>> s = Schedule.from_list([{'t_start': 0, 't_end': 1, 'v_offset': 0.5}])
        >>> s.evaluate(0.3)
        (0.5, 0.0, 0.0)
        """
        f = self.__dict__.get("_numeric")
        if f is None:
            f = sp.lambdify([t_sym], list(self.expressions()), modules="math")
            object.__setattr__(self, "_numeric", f)
        return tuple(float(v) for v in f(float(t)))
