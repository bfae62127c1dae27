"""Quintic piecewise polynomials for path references: waypoint interpolation and recorded-path smoothing.

A path reference needs x_r(t), y_r(t) with continuous derivatives up to the
fourth order (ω̈_r and v⃛_r of the backstepping baseline use them,
:mod:`dsclab.symbolic.flatness`), so both constructions here are quintic
splines (degree 5, C⁴ at every knot):

* :func:`interpolating` — through waypoints at given times,
  ``scipy.interpolate.make_interp_spline(k=5)`` with clamped ends: at each end
  the velocity is given (the mean velocity of the first / last chord) and the
  acceleration is zero, so the path starts and ends moving straight
  (ω_r = 0, v̇_r = 0 there);
* :func:`least_squares` — a recorded path (t, x, y) smoothed by the quintic
  least-squares spline ``scipy.interpolate.make_lsq_spline(k=5)`` on uniform
  knots ``knot_spacing`` seconds apart: the filter's bandwidth is about
  1 / (2 · knot_spacing) Hz and it has at most :data:`MAX_PIECES` pieces.

The result, :class:`QuinticPath`, holds ascending-power coefficients per
piece; :meth:`QuinticPath.sympy` writes each coordinate once as a polynomial in
t − t_i with its coefficients selected by ``Piecewise`` (as
:meth:`dsclab.design.schedule.Schedule.expressions` does), so a CasADi back end
evaluates one polynomial per coordinate.

Examples
--------
>>> import numpy as np
>>> p = interpolating([0.0, 2.0, 4.0], [[0, 0], [1, 0], [2, 1]])
>>> [round(float(v), 9) for v in p.derivatives(np.array([2.0]), 0)[:, 0]]
[1.0, 0.0]
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import sympy as sp

from ..symbolic.symbols import t as t_sym
from .errors import ScenarioError

__all__ = ["QuinticPath", "interpolating", "least_squares", "MAX_PIECES", "DEGREE"]

#: Degree of every piece (C⁴ at the knots).
DEGREE = 5
#: Most pieces a path may have: each coefficient becomes a ``Piecewise`` of this many
#: branches in the compiled reference, so this bounds its size.
MAX_PIECES = 100


@dataclass(frozen=True)
class QuinticPath:
    """x(t), y(t) piecewise polynomial: on [breaks[i], breaks[i+1]) (the last piece also after),
    x = Σ_k cx[i][k] (t − breaks[i])^k, likewise y.

    Examples
    --------
    >>> QuinticPath((0.0, 1.0), ((0, 1, 0, 0, 0, 0),), ((0,) * 6,)).pieces
    1
    """

    breaks: tuple[float, ...]
    cx: tuple[tuple[float, ...], ...]
    cy: tuple[tuple[float, ...], ...]

    def __post_init__(self):
        object.__setattr__(self, "breaks", tuple(float(b) for b in self.breaks))
        for name in ("cx", "cy"):
            rows = tuple(tuple(float(c) for c in row) for row in getattr(self, name))
            object.__setattr__(self, name, rows)
        if len(self.cx) != len(self.breaks) - 1 or len(self.cy) != len(self.cx):
            raise ValueError("one coefficient row per piece")

    @property
    def pieces(self) -> int:
        """Number of polynomial pieces."""
        return len(self.cx)

    def extended(self) -> "QuinticPath":
        """The path with one more piece from its last break on: straight at the end velocity.

        Examples
        --------
        >>> p = QuinticPath((0.0, 1.0), ((0, 1, 0, 0, 0, 0),), ((0,) * 6,)).extended()
        >>> p.pieces, p.cx[-1][:2]
        (2, (1.0, 1.0))
        """
        end = np.array([self.breaks[-1]])
        x, y = self.derivatives(end, 0)[:, 0], self.derivatives(end, 1)[:, 0]
        rows = [(x[i], y[i], 0.0, 0.0, 0.0, 0.0) for i in range(2)]
        return QuinticPath((*self.breaks, self.breaks[-1] + 1.0), (*self.cx, rows[0]),
                           (*self.cy, rows[1]))

    def derivatives(self, t: np.ndarray, order: int, *, left: bool = False) -> np.ndarray:
        """The ``order``-th derivative of (x, y) at the times ``t``: an array (2, len(t)).

        ``left`` evaluates at a break with the piece on its left (a one-sided limit).
        """
        t = np.asarray(t, dtype=float)
        inner = np.asarray(self.breaks[1:-1])
        idx = np.searchsorted(inner, t, side="left" if left else "right")
        tau = t - np.asarray(self.breaks)[idx]
        out = np.zeros((2, t.size))
        for row, coef in enumerate((np.asarray(self.cx), np.asarray(self.cy))):
            c = coef[idx]                                  # (n, 6)
            for k in range(order, DEGREE + 1):
                fact = float(np.prod(np.arange(k - order + 1, k + 1))) if order else 1.0
                out[row] += fact * c[:, k] * tau ** (k - order)
        return out

    def sympy(self, order: int = 0) -> tuple[sp.Expr, sp.Expr]:
        """The ``order``-th derivative of x(t), y(t) as SymPy expressions: one polynomial
        each in t − t_i, its coefficients (and t_i) selected by ``Piecewise``.

        Examples
        --------
        >>> p = QuinticPath((0.0, 1.0), ((0, 1, 0, 0, 0, 0),), ((0,) * 6,))
        >>> p.sympy(), p.sympy(1)
        ((1.0*t, 0), (1.00000000000000, 0))
        """
        conds = [t_sym < b for b in self.breaks[1:-1]]

        def select(values):
            if all(v == values[0] for v in values):
                return sp.Float(values[0]) if values[0] != 0.0 else sp.Integer(0)
            pieces = [(sp.Float(v), c) for v, c in zip(values[:-1], conds)]
            return sp.Piecewise(*pieces, (sp.Float(values[-1]), sp.true))

        tau = t_sym - select(list(self.breaks[:-1]))
        out = []
        for coef in (self.cx, self.cy):
            terms = []
            for k in range(order, DEGREE + 1):
                fact = math.perm(k, order)
                terms.append(select([fact * row[k] for row in coef]) * tau ** (k - order))
            out.append(sum(terms, sp.Integer(0)))
        return out[0], out[1]


def _from_bsplines(bx, by) -> QuinticPath:
    """Ascending-power coefficients of two quintic B-splines on the same knots."""
    from scipy.interpolate import PPoly
    px, py = PPoly.from_spline(bx), PPoly.from_spline(by)
    keep = np.nonzero(np.diff(px.x) > 0)[0]
    breaks = [float(px.x[keep[0]]), *(float(px.x[i + 1]) for i in keep)]
    # PPoly holds descending powers: c[m, i] multiplies (t − x_i)^(DEGREE − m)
    cx = [tuple(px.c[::-1, i]) for i in keep]
    cy = [tuple(py.c[::-1, i]) for i in keep]
    return QuinticPath(tuple(breaks), tuple(cx), tuple(cy))


def interpolating(times: Sequence[float], points: Sequence[Sequence[float]]) -> QuinticPath:
    """The quintic spline through ``points`` at ``times``, clamped at both ends.

    End conditions: velocity = the mean velocity of the first (last) chord,
    acceleration = 0.  ``times`` must be increasing (checked by the caller).

    Examples
    --------
    >>> import numpy as np
    >>> p = interpolating([0.0, 1.0], [[0, 0], [1, 0]])
    >>> [round(float(v), 9) + 0.0 for v in p.derivatives(np.array([0.0, 1.0]), 1)[0]]
    [1.0, 1.0]
    """
    from scipy.interpolate import make_interp_spline
    t = np.asarray(times, dtype=float)
    pts = np.asarray(points, dtype=float)
    out = []
    for j in range(2):
        v0 = (pts[1, j] - pts[0, j]) / (t[1] - t[0])
        v1 = (pts[-1, j] - pts[-2, j]) / (t[-1] - t[-2])
        out.append(make_interp_spline(t, pts[:, j], k=DEGREE,
                                      bc_type=([(1, v0), (2, 0.0)], [(1, v1), (2, 0.0)])))
    return _from_bsplines(*out)


def least_squares(t: Sequence[float], x: Sequence[float], y: Sequence[float], *,
                  knot_spacing: float, where: str = "reference") -> QuinticPath:
    """The quintic least-squares spline of samples (t, x, y) on uniform knots.

    The knots are ``knot_spacing`` apart from t[0] to t[-1] (the last interval
    absorbs the remainder); the end knots are repeated six times.

    Raises
    ------
    ScenarioError
        Naming ``{where}.knot_spacing`` when it gives more than
        :data:`MAX_PIECES` pieces or when some knot interval holds too few
        samples for a unique fit (Schoenberg–Whitney).

    Examples
    --------
    >>> import numpy as np
    >>> tt = np.linspace(0, 10, 201)
    >>> p = least_squares(tt, 0.3 * tt, 0 * tt, knot_spacing=2.0)
    >>> p.pieces, round(float(p.derivatives(np.array([5.0]), 1)[0, 0]), 9)
    (5, 0.3)
    """
    from scipy.interpolate import make_lsq_spline
    t = np.asarray(t, dtype=float)
    span = float(t[-1] - t[0])
    n = max(1, int(np.floor(span / knot_spacing + 1e-9)))
    if n > MAX_PIECES:
        raise ScenarioError(f"{where}.knot_spacing", f"a spacing giving at most {MAX_PIECES} "
                            f"pieces over {span:g} s (at least {span / MAX_PIECES:g} s)",
                            knot_spacing)
    inner = t[0] + knot_spacing * np.arange(1, n)
    knots = np.r_[[t[0]] * (DEGREE + 1), inner, [t[-1]] * (DEGREE + 1)]
    out = []
    for values in (x, y):
        try:
            out.append(make_lsq_spline(t, np.asarray(values, dtype=float), knots, k=DEGREE))
        except (ValueError, np.linalg.LinAlgError) as exc:
            raise ScenarioError(f"{where}.knot_spacing", "a spacing with enough samples in every "
                                "knot interval for the quintic fit", knot_spacing,
                                detail=str(exc).splitlines()[0]) from None
    return _from_bsplines(*out)
