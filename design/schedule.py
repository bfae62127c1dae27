"""The reference velocity schedule (v_r, ω_r, v̇_r) of Section IV, as data.

A schedule is a list of contiguous segments; on each,

    v_r = v_offset + v_amplitude · cos(2π t / v_period),
    ω_r = omega_gain · v_r + omega_offset,
    v̇_r = −v_amplitude · (2π / v_period) · sin(2π t / v_period).

This covers every line of the paper's schedule (e.g. 0.25(1 − cos(πt/5)) is
offset 0.25, amplitude −0.25, period 10 s) without evaluating any string.
After the last segment its formula continues (with ``hold_last``, its
(v_r, ω_r) at the end are held with v̇_r = 0).  For long runs,
:meth:`Schedule.looped` appends a smooth return to the initial velocities and
:meth:`Schedule.repeated` plays a schedule several times back to back;
:meth:`Schedule.jumps` lists where the reference velocities are discontinuous.

Examples
--------
>>> from dsclab.design.schedule import Segment, Schedule
>>> s = Schedule((Segment(0, 5, v_offset=0.25, v_amplitude=-0.25, v_period=10),))
>>> [round(v, 6) for v in s.evaluate(5.0)]
[0.5, 0.0, 0.0]
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from fractions import Fraction
from typing import Any, Mapping, Sequence

import sympy as sp

from ..symbolic.symbols import t as t_sym
from .errors import ScenarioError
from .params import check_number

__all__ = ["Segment", "Schedule", "MAX_SEGMENTS"]

#: Most segments :meth:`Schedule.from_list` accepts (the paper's schedule has 7); every
#: segment becomes a piece of the compiled reference, so the count bounds the build.
MAX_SEGMENTS = 1000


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

    def values(self, t: float) -> tuple[float, float, float]:
        """(v_r, ω_r, v̇_r) of this segment's formula at ``t`` (also outside [t_start, t_end)).

        Examples
        --------
        >>> [round(v, 6) for v in Segment(0, 5, v_offset=0.25, v_amplitude=-0.25,
        ...                               v_period=10).values(2.5)]
        [0.25, 0.0, 0.15708]
        """
        w = 2.0 * math.pi / self.v_period if self.v_amplitude != 0.0 else 0.0
        v = self.v_offset + self.v_amplitude * math.cos(w * t)
        return v, self.omega_gain * v + self.omega_offset, -self.v_amplitude * w * math.sin(w * t)


@dataclass(frozen=True)
class Schedule:
    """Contiguous segments starting at t = 0.

    Examples
    --------
    >>> Schedule.from_list([{'t_start': 0, 't_end': 1, 'v_offset': 0.5}]).segments[0].t_end
    1.0
    """

    segments: tuple[Segment, ...]
    #: After the last segment: hold the last (v_r, ω_r) with v̇_r = 0 (true), or refuse a
    #: run longer than the schedule (false, :class:`~dsclab.design.scenario.Scenario`).
    hold_last: bool = False

    def __post_init__(self):
        if not isinstance(self.hold_last, bool):
            raise ScenarioError("reference.hold_last", "true or false", self.hold_last)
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
        if len(data) > MAX_SEGMENTS:
            raise ScenarioError("reference.segments", f"at most {MAX_SEGMENTS} segments",
                                detail=f"{len(data)} given")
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

    def to_dict(self) -> dict[str, Any]:
        """The ``[reference]`` table (for TOML): the segments, and ``hold_last`` when set.

        Examples
        --------
        >>> Schedule.from_list([{'t_start': 0, 't_end': 1, 'v_offset': 0.5}]).to_dict()['segments'][0]['t_end']
        1.0
        """
        out: dict[str, Any] = {"segments": self.to_list()}
        if self.hold_last:
            out["hold_last"] = True
        return out

    @property
    def end(self) -> float:
        """t_end of the last segment (s), where the schedule's own data ends.

        Examples
        --------
        >>> Schedule.from_list([{'t_start': 0, 't_end': 2.5}]).end
        2.5
        """
        return self.segments[-1].t_end

    def repeated(self, n: int, *, period: float | None = None) -> "Schedule":
        """The segments played ``n`` times back to back, copy k shifted by k · ``period``.

        Parameters
        ----------
        n
            Number of copies, an integer ≥ 1.
        period
            Shift between copies (s); default :attr:`end`.  A period longer
            than :attr:`end` stretches the last segment of each copy to the
            next copy (its formula continues, as after the last segment).

        Returns
        -------
        Schedule
            Its values at t and t + k · period agree for 0 ≤ t < period.  The
            last segment ends at n · period; after it its formula continues.

        Raises
        ------
        ScenarioError
            For ``n`` not an integer ≥ 1, ``period`` not a number ≥ :attr:`end`,
            or a ``period`` that is not a whole multiple of the ``v_period`` of
            every oscillating segment: the formula is written in absolute time
            (module docstring), so only then is a shifted copy the same
            function of the time since its own start.

        Notes
        -----
        Repetition does not make the seam continuous: for the paper's schedule
        v_r jumps from 0.5 m/s (end of the straight line 50–60 s) to 0 (start
        of the first segment) at every t = 60 k (:meth:`jumps`), and the
        paper's closed loop diverges right there (the filters (16), (23)
        differentiate the step).  :meth:`looped` first appends a smooth return.

        Examples
        --------
        >>> s = Schedule.from_list([{'t_start': 0, 't_end': 5, 'v_offset': 0.25,
        ...                          'v_amplitude': -0.25, 'v_period': 10},
        ...                         {'t_start': 5, 't_end': 10, 'v_offset': 0.5}])
        >>> r = s.repeated(3)
        >>> len(r.segments), r.end
        (6, 30.0)
        >>> [round(v, 9) for v in r.evaluate(22.5)] == [round(v, 9) for v in s.evaluate(2.5)]
        True
        >>> s.repeated(0)
        Traceback (most recent call last):
        ...
        dsclab.design.errors.ScenarioError: n: expected an integer >= 1, got 0
        """
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ScenarioError("n", "an integer >= 1", n)
        end = self.end
        if period is None:
            period = end
        period = check_number("period", period, positive=True)
        if period < end:
            raise ScenarioError("period", f"a number >= the schedule's end {end:g} s", period)
        for i, seg in enumerate(self.segments):
            if seg.v_amplitude == 0.0:
                continue
            if not _is_multiple(period, seg.v_period):
                raise ScenarioError(
                    "period", f"a whole multiple of every oscillating segment's v_period "
                    f"(segments[{i}].v_period = {seg.v_period:g} s)", period)
        if n == 1 and period == end:
            return self
        last = len(self.segments) - 1
        segs = []
        for k in range(n):
            shift = k * period
            for i, seg in enumerate(self.segments):
                t_end = (k + 1) * period if i == last else seg.t_end + shift
                segs.append(dataclasses.replace(seg, t_start=seg.t_start + shift, t_end=t_end))
        return Schedule(tuple(segs))

    def looped(self, *, ramp: float, period: float | None = None,
               atol: float = 1e-12) -> "Schedule":
        """One cycle that :meth:`repeated` can play without a jump at the seam.

        After :attr:`end` a half-cosine ramp of ``ramp`` seconds takes (v_r, ω_r)
        from their values at :attr:`end` back to their values at t = 0 with
        v̇_r = 0 at both ends; then they are held until ``period``.

        Parameters
        ----------
        ramp
            Duration of the ramp (s).  The ramp is a segment with
            ``v_period = 2 · ramp``, so :attr:`end` must be a whole multiple of
            ``2 · ramp`` (the formula is in absolute time).
        period
            Length of the cycle (s); default the smallest whole multiple of
            every oscillating segment's ``v_period`` (the ramp's included) that
            is at least :attr:`end` + ``ramp``.
        atol
            Tolerance of the checks below.

        Returns
        -------
        Schedule
            This schedule plus the ramp (and the hold, when ``period`` is
            longer than :attr:`end` + ``ramp``); ``jumps(period=period)`` of it
            is empty.

        Raises
        ------
        ScenarioError
            Naming ``ramp`` when v̇_r is not 0 at :attr:`end` or at t = 0, when
            v_r is equal at both but ω_r is not (a ramp in v_r cannot carry
            ω_r), or when :attr:`end` is not a multiple of ``2 · ramp``; naming
            ``period`` when it is too short or not a multiple of every
            oscillating segment's ``v_period``.

        Examples
        --------
        The paper's schedule ends at 0.5 m/s and starts at rest: a 15 s ramp and
        a 15 s hold give a 90 s cycle (a multiple of its 10 s and 15 s periods).

        >>> from dsclab.design.scenario import Scenario
        >>> ref = Scenario.paper().reference
        >>> ref.jumps(period=60.0)
        [(60.0, -0.5, 0.0, 0.0)]
        >>> cyc = ref.looped(ramp=15.0)
        >>> cyc.end, cyc.jumps(period=90.0), cyc.repeated(2).jumps()
        (90.0, [], [])
        """
        ramp = check_number("ramp", ramp, positive=True)
        end, first, last = self.end, self.segments[0], self.segments[-1]
        (va, wa, da), (vb, wb, db) = last.values(end), first.values(0.0)
        if abs(da) > atol or abs(db) > atol:
            raise ScenarioError("ramp", "a schedule with v̇_r = 0 at its end and at t = 0",
                                detail=f"v̇_r = {da:g} at {end:g} s, {db:g} at 0 s")
        if not _is_multiple(end, 2.0 * ramp):
            raise ScenarioError("ramp", f"a divisor of half the schedule's end {end:g} s "
                                "(the ramp's cosine has period 2·ramp)", ramp)
        if abs(va - vb) > atol:
            gain = (wa - wb) / (va - vb)
            ramp_seg = Segment(end, end + ramp, v_offset=(va + vb) / 2,
                               v_amplitude=(va - vb) / 2, v_period=2.0 * ramp,
                               omega_gain=gain, omega_offset=wa - gain * va)
        elif abs(wa - wb) > atol:
            raise ScenarioError("ramp", "a schedule whose ω_r differs at end and start only "
                                "where v_r does", detail=f"v_r = {va:g} at both, ω_r {wa:g} vs {wb:g}")
        else:
            ramp_seg = Segment(end, end + ramp, v_offset=va, omega_offset=wa)
        periods = [sg.v_period for sg in (*self.segments, ramp_seg) if sg.v_amplitude != 0.0]
        if period is None:
            base = _lcm(periods) if periods else ramp
            period = base * math.ceil((end + ramp) / base - 1e-9)
        period = check_number("period", period, positive=True)
        if period < end + ramp - atol:
            raise ScenarioError("period", f"at least end + ramp = {end + ramp:g} s", period)
        segs = (*self.segments, ramp_seg)
        if period > end + ramp + atol:
            segs += (Segment(end + ramp, period, v_offset=vb, omega_offset=wb),)
        out = Schedule(segs)
        out.repeated(1, period=period)  # validates the period against every v_period
        return out

    def jumps(self, *, period: float | None = None, atol: float = 1e-12
              ) -> list[tuple[float, float, float, float]]:
        """Discontinuities of (v_r, ω_r, v̇_r) at the segment boundaries.

        Parameters
        ----------
        period
            When given, also check the seam of :meth:`repeated` with this
            period: the last formula at ``period`` against the first at 0
            (reported at t = ``period``).
        atol
            Jumps with every component at most this large are not reported.

        Returns
        -------
        list of (t, Δv_r, Δω_r, Δv̇_r)
            Value right of ``t`` minus the limit from the left.

        Examples
        --------
        >>> s = Schedule.from_list([{'t_start': 0, 't_end': 5, 'v_offset': 0.25,
        ...                          'v_amplitude': -0.25, 'v_period': 10},
        ...                         {'t_start': 5, 't_end': 10, 'v_offset': 0.5}])
        >>> s.jumps()
        []
        >>> [tuple(round(x, 9) + 0.0 for x in j) for j in s.jumps(period=10.0)]
        [(10.0, -0.5, 0.0, 0.0)]
        """
        out = []
        # (t, formula on the left, formula on the right, time to evaluate it at)
        pairs = [(b.t_start, a, b, b.t_start)
                 for a, b in zip(self.segments[:-1], self.segments[1:])]
        if self.hold_last:
            v_end, w_end, _ = self.segments[-1].values(self.end)
            pairs.append((self.end, self.segments[-1],
                          Segment(self.end, self.end + 1.0, v_offset=v_end, omega_offset=w_end),
                          self.end))
        if period is not None:
            pairs.append((float(period), self.segments[-1], self.segments[0], 0.0))
        for t, left, right, t_right in pairs:
            d = tuple(r - l for r, l in zip(right.values(t_right), left.values(t)))
            if max(abs(x) for x in d) > atol:
                out.append((t, *d))
        return out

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

        With ``hold_last`` the last (v_r, ω_r) is held after the end, with v̇_r = 0:

        >>> ramp = Schedule.from_list([{'t_start': 0, 't_end': 5, 'v_offset': 0.25,
        ...                             'v_amplitude': -0.25, 'v_period': 20}])
        >>> held = Schedule(ramp.segments, hold_last=True)
        >>> [round(v, 6) + 0.0 for v in held.evaluate(8.0)], held.jumps()[0][0]
        ([0.25, 0.0, 0.0], 5.0)
        """
        f = sp.Float

        def select(values):
            if all(v == values[0] for v in values):
                return values[0]
            pieces = [(v, t_sym < s.t_end) for v, s in zip(values[:-1], segs[:-1])]
            return sp.Piecewise(*pieces, (values[-1], sp.true))

        segs = self.segments
        if self.hold_last:   # after the end: the last (v_r, ω_r) held, v̇_r = 0
            v_end, w_end, _ = segs[-1].values(self.end)
            segs = (*segs, Segment(self.end, self.end + 1.0, v_offset=v_end, omega_offset=w_end))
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


def _is_multiple(x: float, base: float) -> bool:
    """Whether x is a whole multiple of base (relative tolerance 1e-9)."""
    ratio = x / base
    return round(ratio) >= 1 and abs(ratio - round(ratio)) <= 1e-9 * max(1.0, ratio)


def _lcm(values: Sequence[float]) -> float:
    """Least common multiple of positive numbers given to 1e-6 (as fractions)."""
    fr = [Fraction(v).limit_denominator(10**6) for v in values]
    num = math.lcm(*(f.numerator for f in fr))
    den = math.gcd(*(f.denominator for f in fr))
    return float(Fraction(num, den))
