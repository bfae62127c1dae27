"""The ``[reference]`` table of a scenario: a speed schedule or a path (x_r(t), y_r(t)).

``kind`` selects how the reference is given:

``"segments"`` (default)
    the paper's speed schedule, :class:`~dsclab.design.schedule.Schedule`
    (``[[reference.segments]]``, ``hold_last``);
``"waypoints"``
    ``points = [[x, y], ...]`` (2 to :data:`MAX_WAYPOINTS`) passed at ``times = [...]``
    or, with ``speed = v``, at times proportional to the chord lengths; smoothed by
    the clamped quintic spline of :func:`dsclab.design.splines.interpolating`;
``"lemniscate"``
    the figure-8 of Gerono, x = c_x + a sin(2πt/T), y = c_y + (a/2) sin(4πt/T)
    (``a``, ``period`` T, optional ``center``);
``"circle"``
    ``radius``, ``speed``, optional ``center``, ``clockwise``: starts at the
    bottom (top when clockwise) heading along +x;
``"line"``
    ``start = [x, y]``, ``heading`` (rad), ``speed``;
``"csv"``
    a recorded path: columns t, x, y from ``file = "..."`` (relative to the
    scenario file, :mod:`dsclab.design.csv_path`) or inline arrays ``t``, ``x``,
    ``y``; smoothed by the least-squares quintic spline of
    :func:`dsclab.design.splines.least_squares` with knots ``knot_spacing``
    seconds apart (default 2 s).

Every path kind derives (θ_r, v_r, ω_r, v̇_r) from the flat outputs by
:mod:`dsclab.symbolic.flatness`, accepts ``omega_max`` (rad/s, the bound
:mod:`dsclab.design.reference_check` holds ω_r to; default
:data:`DEFAULT_OMEGA_MAX`) and, for the kinds that end (waypoints, csv),
``hold_last``: after the end the path goes straight on at its end velocity.

Examples
--------
>>> ref, initial = reference_from_dict({"segments": [{"t_start": 0, "t_end": 1}]}, None)
>>> ref.end, initial
(1.0, None)
>>> ref, initial = reference_from_dict({"kind": "circle", "radius": 2, "speed": 0.5}, None)
>>> [round(v, 6) for v in ref.evaluate(3.0)], initial["reference"]
([0.5, 0.25, 0.0], [0.0, -2.0, 0.0])
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import sympy as sp

from ..symbolic.flatness import XR_DERIVATIVES, YR_DERIVATIVES, flat_map, flat_zr
from ..symbolic.symbols import t as t_sym
from .errors import ScenarioError
from .params import check_number
from .schedule import Schedule
from .splines import MAX_PIECES, QuinticPath, interpolating
from .toml_input import check_table, check_vector

__all__ = ["reference_from_dict", "REFERENCE_KINDS", "PathReference", "Lemniscate", "Circle",
           "Line", "SplinePath", "DEFAULT_OMEGA_MAX", "MAX_WAYPOINTS", "is_path", "require_segments"]

#: Values of ``reference.kind``.
REFERENCE_KINDS = ("segments", "waypoints", "lemniscate", "circle", "line", "csv")
#: Default ``reference.omega_max`` (rad/s): ten times the paper's largest ω_r (0.1 rad/s).
DEFAULT_OMEGA_MAX = 1.0
#: Most waypoints (each gap becomes one quintic piece of the compiled reference).
MAX_WAYPOINTS = MAX_PIECES + 1
#: Largest |pose(0) − initial.reference| accepted as "the same" (m, rad).
POSE_ATOL = 1e-9


@lru_cache(maxsize=1)
def _numeric_map():
    """The flat map (θ, v, ω, v̇, ω̇, v̈, ω̈, v⃛) as one NumPy function of the derivatives 1..4."""
    m = flat_map()
    args = [*XR_DERIVATIVES[:4], *YR_DERIVATIVES[:4]]
    exprs = [m.theta_r, m.v_r, m.omega_r, m.vdot_r, *m.ref_hi()]
    return sp.lambdify(args, exprs, modules="numpy")


class PathReference:
    """What every path kind shares: the schedule interface of the simulator, from flatness.

    Subclasses give :meth:`_flat` (derivatives 0..4 of x_r, y_r at times t,
    shape (5, 2, n)), :meth:`_sympy` (x_r(t), y_r(t)), ``kind`` and :meth:`_table`.
    """

    @property
    def end(self) -> float:
        """Where the path's own data ends (s): ``math.inf`` for periodic or unbounded paths."""
        return math.inf

    def signals(self, t) -> np.ndarray:
        """(θ_r, v_r, ω_r, v̇_r, ω̇_r, v̈_r, ω̈_r, v⃛_r) at the times ``t``: an array (8, n).

        Examples
        --------
        >>> Circle(radius=2.0, speed=0.5).signals([0.0, 1.0]).shape
        (8, 2)
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        d = self._flat(t)
        vals = _numeric_map()(*d[1:, 0], *d[1:, 1])
        return np.array([np.broadcast_to(np.asarray(v, dtype=float), t.shape) for v in vals])

    def pose(self, t):
        """(x_r, y_r, θ_r) at ``t`` (a float, or an array: then three arrays).

        Examples
        --------
        >>> [round(v, 6) + 0.0 for v in Line(start=(1.0, 2.0), heading=0.0, speed=0.5).pose(2.0)]
        [2.0, 2.0, 0.0]
        """
        scalar = np.ndim(t) == 0
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        d = self._flat(tt)
        theta = np.arctan2(d[1, 1], d[1, 0])
        out = (d[0, 0], d[0, 1], theta)
        return tuple(float(v[0]) for v in out) if scalar else out

    def evaluate(self, t: float) -> tuple[float, float, float]:
        """(v_r, ω_r, v̇_r) at time ``t``.

        Examples
        --------
        >>> [round(v, 9) for v in Circle(radius=2.0, speed=0.5).evaluate(1.0)]
        [0.5, 0.25, 0.0]
        """
        s = self.signals([float(t)])[:, 0]
        return float(s[1]), float(s[2]), float(s[3])

    def expressions(self) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
        """(v_r, ω_r, v̇_r) as SymPy expressions in ``t`` (the flat map of the path).

        Examples
        --------
        >>> from dsclab.symbolic.symbols import t
        >>> v, w, vd = Circle(radius=2.0, speed=0.5).expressions()
        >>> round(float(v.subs(t, 1.0)), 12), round(float(w.subs(t, 1.0)), 12)
        (0.5, 0.25)
        """
        cached = self.__dict__.get("_expressions")
        if cached is None:
            (x1, y1), (x2, y2) = self._sympy_derivatives()
            cached = flat_zr([x1, x2], [y1, y2])
            object.__setattr__(self, "_expressions", cached)
        return cached

    def _sympy_derivatives(self):
        """((ẋ_r, ẏ_r), (ẍ_r, ÿ_r)) as SymPy expressions in ``t``."""
        x, y = self._sympy()
        return [(sp.diff(x, t_sym, k), sp.diff(y, t_sym, k)) for k in (1, 2)]

    def jumps(self, *, period: float | None = None, atol: float = 1e-12
              ) -> list[tuple[float, float, float, float]]:
        """Discontinuities of (v_r, ω_r, v̇_r): none inside a path (C⁴); the seam of ``period``.

        Examples
        --------
        >>> Lemniscate(a=2.0, period=40.0).jumps(period=40.0)
        []
        """
        out = []
        for t, left, right in self._seams(period):
            d = tuple(r - l for r, l in zip(right, left))
            if max(abs(x) for x in d) > atol:
                out.append((t, *d))
        return out

    def _zr(self, t: float, *, left: bool = False) -> tuple[float, float, float]:
        """(v_r, ω_r, v̇_r) at ``t`` (``left``: the limit from the left at a break)."""
        d = self._flat(np.array([float(t)]), left)
        s = _numeric_map()(*d[1:, 0], *d[1:, 1])
        return tuple(float(np.asarray(v).ravel()[0]) for v in s[1:4])

    def _seams(self, period):
        if period is None:
            return []
        return [(float(period), self._zr(period, left=True), self._zr(0.0))]

    def to_dict(self) -> dict[str, Any]:
        """The ``[reference]`` table (for TOML) that :func:`reference_from_dict` reads back.

        Examples
        --------
        >>> Circle(radius=2.0, speed=0.5).to_dict()["kind"]
        'circle'
        """
        out = {"kind": self.kind, **self._table()}
        if self.omega_max != DEFAULT_OMEGA_MAX:
            out["omega_max"] = self.omega_max
        return out


def _check_common(obj) -> None:
    object.__setattr__(obj, "omega_max", check_number("reference.omega_max", obj.omega_max,
                                                      positive=True))


def _sin_derivs(amp: float, w: float, t: np.ndarray, *, cosine: bool = False) -> np.ndarray:
    """d^k/dt^k of amp · sin(w t) (or amp · cos(w t)), k = 0..4: an array (5, n)."""
    s, c = np.sin(w * t), np.cos(w * t)
    cycle = (c, -s, -c, s) if cosine else (s, c, -s, -c)
    return np.array([amp * w ** k * cycle[k % 4] for k in range(5)])


@dataclass(frozen=True)
class Lemniscate(PathReference):
    """The figure-8 of Gerono: x = c_x + a sin(2πt/T), y = c_y + (a/2) sin(4πt/T).

    Starts at the center heading 45° (ẋ = ẏ = 2πa/T at t = 0); the speed
    ranges over [√7/4, √2] · 2πa/T.

    Examples
    --------
    >>> ref = Lemniscate(a=2.0, period=40.0)
    >>> round(ref.evaluate(0.0)[0], 6), round(math.sqrt(2) * 2 * math.pi * 2 / 40, 6)
    (0.444288, 0.444288)
    """

    a: float
    period: float
    center: tuple[float, float] = (0.0, 0.0)
    omega_max: float = DEFAULT_OMEGA_MAX
    kind = "lemniscate"
    #: An unbounded path covers any duration (no end to hold after).
    hold_last = True

    def __post_init__(self):
        for name in ("a", "period"):
            object.__setattr__(self, name, check_number(f"reference.{name}", getattr(self, name),
                                                        positive=True))
        object.__setattr__(self, "center", check_vector("reference.center", self.center, 2))
        _check_common(self)

    def _flat(self, t, left=False):
        w = 2 * math.pi / self.period
        x, y = _sin_derivs(self.a, w, t), _sin_derivs(self.a / 2, 2 * w, t)
        x[0] += self.center[0]
        y[0] += self.center[1]
        return np.stack([x, y], axis=1)

    def _sympy(self):
        w = 2 * sp.pi / sp.Float(self.period)
        return (sp.Float(self.center[0]) + sp.Float(self.a) * sp.sin(w * t_sym),
                sp.Float(self.center[1]) + sp.Float(self.a / 2) * sp.sin(2 * w * t_sym))

    def _table(self):
        return {"a": self.a, "period": self.period, "center": list(self.center)}


@dataclass(frozen=True)
class Circle(PathReference):
    """A circle of ``radius`` at ``speed``, from the bottom of it (top when ``clockwise``) heading +x.

    Examples
    --------
    >>> [round(v, 6) + 0.0 for v in Circle(radius=1.0, speed=0.5, clockwise=True).evaluate(0.0)]
    [0.5, -0.5, 0.0]
    """

    radius: float
    speed: float
    center: tuple[float, float] = (0.0, 0.0)
    clockwise: bool = False
    omega_max: float = DEFAULT_OMEGA_MAX
    kind = "circle"
    #: An unbounded path covers any duration (no end to hold after).
    hold_last = True

    def __post_init__(self):
        for name in ("radius", "speed"):
            object.__setattr__(self, name, check_number(f"reference.{name}", getattr(self, name),
                                                        positive=True))
        object.__setattr__(self, "center", check_vector("reference.center", self.center, 2))
        if not isinstance(self.clockwise, bool):
            raise ScenarioError("reference.clockwise", "true or false", self.clockwise)
        _check_common(self)

    def _flat(self, t, left=False):
        w, sgn = self.speed / self.radius, (1.0 if self.clockwise else -1.0)
        x = _sin_derivs(self.radius, w, t)
        y = _sin_derivs(sgn * self.radius, w, t, cosine=True)
        x[0] += self.center[0]
        y[0] += self.center[1]
        return np.stack([x, y], axis=1)

    def _sympy(self):
        w, sgn = sp.Float(self.speed / self.radius), (1 if self.clockwise else -1)
        r = sp.Float(self.radius)
        return (sp.Float(self.center[0]) + r * sp.sin(w * t_sym),
                sp.Float(self.center[1]) + sgn * r * sp.cos(w * t_sym))

    def _table(self):
        return {"radius": self.radius, "speed": self.speed, "center": list(self.center),
                "clockwise": self.clockwise}


@dataclass(frozen=True)
class Line(PathReference):
    """A straight line from ``start`` along ``heading`` (rad) at ``speed``.

    Examples
    --------
    >>> Line(start=(0.0, 0.0), heading=0.5, speed=0.3).evaluate(7.0)
    (0.3, 0.0, 0.0)
    """

    start: tuple[float, float]
    heading: float
    speed: float
    omega_max: float = DEFAULT_OMEGA_MAX
    kind = "line"
    #: An unbounded path covers any duration (no end to hold after).
    hold_last = True

    def __post_init__(self):
        object.__setattr__(self, "start", check_vector("reference.start", self.start, 2))
        object.__setattr__(self, "heading", check_number("reference.heading", self.heading))
        object.__setattr__(self, "speed", check_number("reference.speed", self.speed,
                                                       positive=True))
        _check_common(self)

    def _flat(self, t, left=False):
        out = np.zeros((5, 2, t.size))
        for j, (p0, c) in enumerate(zip(self.start, (math.cos(self.heading),
                                                      math.sin(self.heading)))):
            out[0, j] = p0 + self.speed * c * t
            out[1, j] = self.speed * c
        return out

    def _sympy(self):
        return tuple(sp.Float(p0) + sp.Float(self.speed * c) * t_sym for p0, c in
                     zip(self.start, (math.cos(self.heading), math.sin(self.heading))))

    def _table(self):
        return {"start": list(self.start), "heading": self.heading, "speed": self.speed}


@dataclass(frozen=True)
class SplinePath(PathReference):
    """A quintic spline path: ``kind`` "waypoints" or "csv", with the data it was built from.

    ``source`` is the ``[reference]`` table without ``kind``, ``hold_last`` and
    ``omega_max`` (for csv: inline ``t``, ``x``, ``y``), so :meth:`to_dict` needs
    no file.  ``path`` is the spline; with ``hold_last`` its last piece is the
    straight continuation (:meth:`~dsclab.design.splines.QuinticPath.extended`).

    Examples
    --------
    >>> ref, _ = reference_from_dict({"kind": "waypoints", "points": [[0, 0], [1, 0], [2, 1]],
    ...                               "speed": 0.5}, None)
    >>> round(ref.end, 9), ref.path.pieces
    (4.828427125, 2)
    """

    kind: str
    source: tuple[tuple[str, Any], ...]
    path: QuinticPath
    end_time: float
    hold_last: bool = False
    omega_max: float = DEFAULT_OMEGA_MAX

    def __post_init__(self):
        if not isinstance(self.hold_last, bool):
            raise ScenarioError("reference.hold_last", "true or false", self.hold_last)
        _check_common(self)

    @property
    def end(self) -> float:
        """The time of the last waypoint or sample (s)."""
        return self.end_time

    @property
    def points(self) -> tuple | None:
        """The waypoints the spline passes through (``kind = "waypoints"``), else None.

        Examples
        --------
        >>> ref, _ = reference_from_dict({"kind": "waypoints", "points": [[0, 0], [1, 0]],
        ...                               "speed": 0.5}, None)
        >>> [list(p) for p in ref.points]
        [[0.0, 0.0], [1.0, 0.0]]
        """
        return dict(self.source).get("points") if self.kind == "waypoints" else None

    def _flat(self, t, left=False):
        p = self.path.extended() if self.hold_last else self.path
        return np.stack([p.derivatives(t, k, left=left) for k in range(5)])

    def _sympy(self):
        return (self.path.extended() if self.hold_last else self.path).sympy()

    def _sympy_derivatives(self):
        p = self.path.extended() if self.hold_last else self.path
        return [p.sympy(1), p.sympy(2)]

    def _seams(self, period):
        out = []
        if self.hold_last:
            out.append((self.end_time, self._zr(self.end_time, left=True),
                        self._zr(self.end_time)))
        return out + super()._seams(period)

    def _table(self):
        out = {k: _plain(v) for k, v in self.source}
        if self.hold_last:
            out["hold_last"] = True
        return out


def _plain(value):
    """Tuples (hashable storage) back to lists for TOML."""
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def _frozen(value):
    if isinstance(value, (list, tuple)):
        return tuple(_frozen(v) for v in value)
    return value


def is_path(reference) -> bool:
    """Whether ``reference`` is a path (any kind but ``segments``).

    Examples
    --------
    >>> is_path(Circle(radius=1.0, speed=0.1)), is_path(reference_from_dict(
    ...     {"segments": [{"t_start": 0, "t_end": 1}]}, None)[0])
    (True, False)
    """
    return isinstance(reference, PathReference)


def require_segments(reference, what: str) -> None:
    """Refuse a path reference where ``what`` needs the segments of a speed schedule.

    Examples
    --------
    >>> require_segments(Circle(radius=1.0, speed=0.1), "the Theorem 1 study")
    Traceback (most recent call last):
    ...
    dsclab.design.errors.ScenarioError: reference.kind: expected "segments" (the Theorem 1 study works on the segments of a speed schedule), got 'circle'
    """
    if is_path(reference):
        raise ScenarioError("reference.kind", f'"segments" ({what} works on the segments of a '
                            "speed schedule)", reference.kind)


_COMMON = {"kind": False, "omega_max": False}
_FIELDS = {
    "lemniscate": {"a": True, "period": True, "center": False},
    "circle": {"radius": True, "speed": True, "center": False, "clockwise": False},
    "line": {"start": True, "heading": True, "speed": True},
    "waypoints": {"points": True, "speed": False, "times": False, "hold_last": False},
    "csv": {"file": False, "t": False, "x": False, "y": False, "knot_spacing": False,
            "hold_last": False},
}


def reference_from_dict(data: Mapping[str, Any], initial: Mapping[str, Any] | None, *,
                        base_dir: str | Path | None = None):
    """The reference of a ``[reference]`` table, and the ``[initial]`` table to build with.

    Parameters
    ----------
    data
        The ``[reference]`` table.
    initial
        The ``[initial]`` table (or None when the file has none).
    base_dir
        The folder a ``kind = "csv"`` ``file`` is relative to (default the
        working directory).

    Returns
    -------
    (reference, initial)
        A path reference fills ``initial.reference`` with the path's pose at
        t = 0 when the file leaves it out (the other initial values default as
        in :class:`~dsclab.design.scenario.Initial`).

    Raises
    ------
    ScenarioError
        One line naming the field: unknown kind or key, a bad value, or a
        given ``initial.reference`` that is not the path's pose at t = 0.

    Examples
    --------
    >>> reference_from_dict({"kind": "circle", "radius": 1, "speed": 0.1},
    ...                     {"reference": [5, 0, 0]})
    Traceback (most recent call last):
    ...
    dsclab.design.errors.ScenarioError: initial.reference: expected the path's pose at t = 0, [0, -1, 0] (or leave it out), got [5, 0, 0]
    """
    if not isinstance(data, Mapping):
        raise ScenarioError("reference", "a table", type(data).__name__)
    kind = data.get("kind", "segments")
    if kind not in REFERENCE_KINDS:
        raise ScenarioError("reference.kind", f"one of {', '.join(map(repr, REFERENCE_KINDS))}",
                            kind)
    if kind == "segments":
        ref = check_table("reference", data, {"kind": False, "segments": True,
                                              "hold_last": False})
        schedule = Schedule.from_list(ref["segments"])
        return Schedule(schedule.segments, hold_last=ref.get("hold_last", False)), initial
    check_table("reference", data, {**_COMMON, **_FIELDS[kind]})
    common = {"omega_max": data.get("omega_max", DEFAULT_OMEGA_MAX)}
    if kind == "lemniscate":
        ref = Lemniscate(a=data["a"], period=data["period"], center=data.get("center", (0, 0)),
                         **common)
    elif kind == "circle":
        ref = Circle(radius=data["radius"], speed=data["speed"],
                     center=data.get("center", (0, 0)), clockwise=data.get("clockwise", False),
                     **common)
    elif kind == "line":
        ref = Line(start=data["start"], heading=data["heading"], speed=data["speed"], **common)
    elif kind == "waypoints":
        ref = _waypoints(data, common)
    else:
        from .csv_path import csv_reference
        ref = csv_reference(data, common, base_dir=base_dir)
    return ref, _initial_for(ref, initial)


def _initial_for(ref: PathReference, initial):
    pose = [float(v) for v in ref.pose(0.0)]
    if initial is None:
        from .scenario import Initial
        return {**Initial().to_dict(), "reference": pose}
    if not isinstance(initial, Mapping):
        raise ScenarioError("initial", "a table", type(initial).__name__)
    if "reference" not in initial:
        return {**initial, "reference": pose}
    given = check_vector("initial.reference", initial["reference"], 3)
    diff = [given[0] - pose[0], given[1] - pose[1],
            math.remainder(given[2] - pose[2], 2 * math.pi)]
    if max(abs(d) for d in diff) > POSE_ATOL:
        shown = "[" + ", ".join(f"{v:.10g}" for v in pose) + "]"
        raise ScenarioError("initial.reference", f"the path's pose at t = 0, {shown} (or leave "
                            "it out)", initial["reference"])
    return {**initial, "reference": pose}


def _waypoints(data: Mapping[str, Any], common: dict) -> SplinePath:
    pts = data["points"]
    if not isinstance(pts, (list, tuple)) or len(pts) < 2:
        raise ScenarioError("reference.points", "an array of at least 2 points [x, y]",
                            detail=f"{len(pts) if isinstance(pts, (list, tuple)) else 0} given")
    if len(pts) > MAX_WAYPOINTS:
        raise ScenarioError("reference.points", f"at most {MAX_WAYPOINTS} points",
                            detail=f"{len(pts)} given")
    points = [check_vector(f"reference.points[{i}]", p, 2) for i, p in enumerate(pts)]
    for i in range(1, len(points)):
        if points[i] == points[i - 1]:
            raise ScenarioError(f"reference.points[{i}]", f"a point other than points[{i - 1}] "
                                "(the path must move between waypoints)", list(points[i]))
    has_speed, has_times = "speed" in data, "times" in data
    if has_speed == has_times:
        raise ScenarioError("reference.speed", "exactly one of speed and times",
                            detail="both given" if has_speed else "neither given")
    if has_speed:
        speed = check_number("reference.speed", data["speed"], positive=True)
        chords = [math.dist(points[i - 1], points[i]) for i in range(1, len(points))]
        times = list(np.concatenate([[0.0], np.cumsum(chords) / speed]))
    else:
        raw = data["times"]
        if not isinstance(raw, (list, tuple)) or len(raw) != len(points):
            raise ScenarioError("reference.times", f"an array of {len(points)} times (one per "
                                "point)", detail=f"{len(raw) if isinstance(raw, (list, tuple)) else 0} given")
        times = [check_number(f"reference.times[{i}]", v) for i, v in enumerate(raw)]
        if times[0] != 0.0:
            raise ScenarioError("reference.times[0]", "0", times[0])
        for i in range(1, len(times)):
            if times[i] <= times[i - 1]:
                raise ScenarioError(f"reference.times[{i}]", f"a time greater than "
                                    f"times[{i - 1}] = {times[i - 1]:g}", times[i])
    path = interpolating(times, points)
    source = {"points": _frozen([list(p) for p in points])}
    source.update({"speed": speed} if has_speed else {"times": tuple(times)})
    return SplinePath(kind="waypoints", source=tuple(source.items()), path=path,
                      end_time=float(times[-1]), hold_last=data.get("hold_last", False), **common)
