"""Whether two formulas say the same thing: a condition, a corrected form.

``dsclab check`` compares the condition and the corrected form a check derives
with the ones recorded in ``symbolic/expected.toml``.  Strings would flag a
reordered sum as a change and miss nothing else; these functions compare the
formulas instead:

- :func:`equivalent_conditions` — two SymPy Booleans (relationals, ``And`` /
  ``Or`` / ``Not`` of them).  ``a op b`` is read as ``(a − b) op 0``; two
  relationals are equivalent when their differences are proportional with a
  factor SymPy proves positive (same operator) or negative (mirrored operator;
  any non-zero factor for ``Eq`` / ``Ne``).  ``And`` / ``Or`` match when their
  arguments pair off.  When the structure decides nothing, the truth values are
  compared at seeded random points; an equation (``Eq``) that the structure
  cannot match is a difference, since random points never land on it.
- :func:`equivalent_forms` — two corrected forms (an ``Eq``, an expression, a
  matrix, a tuple, or an inequality): by difference, ``is_zero(a − b)``, after a
  cheap numeric screen, falling back to seeded random points.

Symbols are matched by *name* (the recorded formula is parsed from text and
cannot know the assumptions of the check's symbols).

Examples
--------
>>> import sympy as sp
>>> x, y = sp.symbols('x y', real=True)
>>> equivalent_conditions(x > y, 2*x > 2*y).equal
True
>>> r = equivalent_conditions(x > y, x >= y)
>>> r.equal, r.how
(False, 'different operators (> vs >=) on proportional sides')
>>> equivalent_forms(sp.Eq(x, y + 1), sp.Eq(x - 1, y)).equal
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np
import sympy as sp
from sympy.core.function import AppliedUndef
from sympy.logic.boolalg import Boolean, BooleanAtom

from .checking import is_zero, sample_point

__all__ = ["Equivalence", "align_symbols", "equivalent_conditions", "equivalent_forms"]

_OP = {sp.StrictGreaterThan: ">", sp.GreaterThan: ">=", sp.StrictLessThan: "<",
       sp.LessThan: "<=", sp.Equality: "==", sp.Unequality: "!="}
_MIRROR = {">": "<", "<": ">", ">=": "<=", "<=": ">="}


@dataclass(frozen=True)
class Equivalence:
    """The outcome of a comparison: equal or not, how it was decided, and a witness.

    Examples
    --------
    >>> bool(Equivalence(False, 'x', {'x': 1.0}))
    False
    """

    equal: bool
    how: str
    point: Mapping[str, float] | None = None

    def __bool__(self) -> bool:
        return self.equal


def align_symbols(expr: sp.Basic, like: sp.Basic) -> sp.Basic:
    """``expr`` with each symbol replaced by the symbol of ``like`` of the same name.

    Examples
    --------
    >>> a, a_pos = sp.Symbol('a'), sp.Symbol('a', positive=True)
    >>> align_symbols(a + 1, a_pos).free_symbols == {a_pos}
    True
    """
    by_name = {s.name: s for s in like.free_symbols if isinstance(s, sp.Symbol)}
    swap = {s: by_name[s.name] for s in expr.free_symbols
            if isinstance(s, sp.Symbol) and s.name in by_name and by_name[s.name] != s}
    return expr.xreplace(swap) if swap else expr


def _as_basic(obj) -> sp.Basic:
    if isinstance(obj, sp.MatrixBase):
        return sp.ImmutableMatrix(obj)
    if isinstance(obj, (tuple, list)):
        return sp.Tuple(*obj)
    return sp.sympify(obj, strict=True)     # strict: a string is never evaluated


def _ratio_sign(da: sp.Expr, db: sp.Expr) -> int | None:
    """+1 / −1 when ``da / db`` is provably positive / negative, 0 when provably
    non-zero of unknown sign, None when nothing is proved.

    A ratio whose sign changes at a few seeded points is None at once (no
    symbolic work: factoring a large rational function can take a minute)."""
    syms = sorted(da.free_symbols | db.free_symbols, key=lambda s: s.name)
    f = _evaluator([da, db], syms, modules="math")
    signs = set()
    if f is not None:
        for _, args in _points(syms, 6, 1):
            try:
                a, b = (float(v) for v in f(*args))
            except _SKIP:
                continue
            if b != 0 and a != 0 and math.isfinite(a / b):
                signs.add(a / b > 0)
    if len(signs) > 1:
        return None
    try:
        ratio = sp.cancel(sp.together(da / db))
    except (TypeError, ValueError, NotImplementedError, ZeroDivisionError):  # pragma: no cover
        return None
    if ratio.is_positive:
        return 1
    if ratio.is_negative:
        return -1
    if ratio.is_number and ratio.is_nonzero:
        return 0
    if sp.count_ops(ratio) > 200:
        return None
    factored = sp.factor(ratio)
    if factored.is_positive:
        return 1
    if factored.is_negative:
        return -1
    return 0 if factored.is_nonzero else None


def _relational(a: sp.Rel, b: sp.Rel) -> tuple[bool | None, str]:
    oa, ob = _OP[type(a)], _OP[type(b)]
    da, db = a.lhs - a.rhs, b.lhs - b.rhs
    if da == 0 or db == 0:
        return None, ""
    sign = _ratio_sign(da, db)
    if sign is None:
        return None, ""
    eq_a, eq_b = oa in ("==", "!="), ob in ("==", "!=")
    if eq_a or eq_b:
        if oa == ob:
            return True, "the same equation up to a non-zero factor"
        return False, f"different operators ({oa} vs {ob}) on proportional sides"
    if sign == 0:
        return None, ""
    if (oa == ob and sign > 0) or (_MIRROR[oa] == ob and sign < 0):
        return True, "the same inequality up to a positive factor"
    if oa == ob or _MIRROR[oa] == ob:
        return False, "the inequality is reversed"
    return False, f"different operators ({oa} vs {ob}) on proportional sides"


def _structural(a: sp.Basic, b: sp.Basic) -> tuple[bool | None, str]:
    """(True / False / None = undecided, reason) for two Booleans."""
    if a == b:
        return True, "identical"
    if isinstance(a, BooleanAtom) and isinstance(b, BooleanAtom):
        return False, f"{a} vs {b}"
    if isinstance(a, sp.Rel) and isinstance(b, sp.Rel):
        return _relational(a, b)
    if isinstance(a, sp.Not) and isinstance(b, sp.Not):
        return _structural(a.args[0], b.args[0])
    if isinstance(a, (sp.And, sp.Or)) and type(a) is type(b):
        rest_a, rest_b = list(a.args), list(b.args)
        for x in list(rest_a):                     # pair off the equivalent arguments
            for y in rest_b:
                if _structural(x, y)[0]:
                    rest_a.remove(x)
                    rest_b.remove(y)
                    break
        if not rest_a and not rest_b:
            return True, f"the same {type(a).__name__} up to order and positive factors"
        if len(rest_a) == len(rest_b) and all(_structural(x, y)[0] is False
                                              for x in rest_a for y in rest_b):
            why = _structural(rest_a[0], rest_b[0])[1]
            return False, f"{sp.sstr(rest_a[0])} vs {sp.sstr(rest_b[0])}: {why}"
    return None, ""


def _has_equation(expr: sp.Basic) -> bool:
    return bool(expr.atoms(sp.Equality, sp.Unequality))


def _evaluator(exprs, syms, modules="mpmath"):
    try:
        return sp.lambdify(syms, list(exprs), modules=modules)
    except Exception:  # noqa: BLE001 - a formula the printer cannot translate
        return None


_SKIP = (ZeroDivisionError, ValueError, TypeError, OverflowError, NameError, AttributeError)


def _points(syms, trials: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(trials):
        point = sample_point(syms, rng)
        yield point, [point[s] for s in syms]


def _named(point) -> dict[str, float]:
    return {s.name: float(v) for s, v in point.items()}


def equivalent_conditions(got: Boolean, expected: Boolean, *, trials: int = 200,
                          seed: int = 0) -> Equivalence:
    """Whether two conditions (SymPy Booleans) hold at the same points.

    First structurally (see the module docstring); when that decides nothing,
    by their truth values at ``trials`` seeded random points
    (:func:`~dsclab.symbolic.checking.sample_point`, real symbols at four scales)
    and next to the boundaries between them (bisection between two points where
    one condition's truth value changes; the other must change at the same place):
    a point where they differ makes them different, else they are "numerically
    equivalent".

    Parameters
    ----------
    got, expected
        The two conditions; ``expected``'s symbols are matched to ``got``'s by name.
    trials, seed
        The numeric fallback.

    Examples
    --------
    >>> x, y = sp.symbols('x y', real=True)
    >>> equivalent_conditions(y < x, x > y).equal
    True
    >>> equivalent_conditions(sp.And(x > 0, y > 1), sp.And(y > 1, 3*x > 0)).how
    'the same And up to order and positive factors'
    >>> r = equivalent_conditions(x > 1, x > 2)
    >>> r.equal, sorted(r.point)
    (False, ['x'])
    """
    try:
        got, expected = _as_basic(got), _as_basic(expected)
    except (sp.SympifyError, TypeError) as exc:
        return Equivalence(False, f"not a SymPy object: {exc}")
    expected = align_symbols(expected, got)
    for side in (got, expected):
        if not isinstance(side, Boolean):
            return Equivalence(False, f"{sp.sstr(side)} is not a condition (a SymPy Boolean)")
    decided, why = _structural(got, expected)
    if decided is not None:
        return Equivalence(decided, why)
    if _has_equation(got) or _has_equation(expected):
        return Equivalence(False, "an equation the structural comparison cannot match "
                                  "(random points never satisfy an equation)")
    syms = sorted(got.free_symbols | expected.free_symbols, key=lambda s: s.name)
    f = _evaluator([got, expected], syms, modules="math")     # truth values: floats suffice
    if f is None:
        return Equivalence(False, "the conditions cannot be evaluated numerically")
    def truth(args):
        try:
            return tuple(bool(v) for v in f(*[float(v) for v in args]))
        except _SKIP:
            return None

    # points at several scales of the real symbols (positive ones keep their range), so a
    # set like {V <= mu} is entered, not only sampled where it is false
    rng = np.random.default_rng(seed)
    seen: list[tuple[np.ndarray, tuple[bool, bool]]] = []
    for i in range(trials):
        half = 2.0 * (0.25 ** (i % 4))
        point = sample_point(syms, rng, real=(-half, half))
        args = np.array([point[s] for s in syms], dtype=float)
        tv = truth(args)
        if tv is None:
            continue
        if tv[0] != tv[1]:
            return Equivalence(False, f"the truth values differ (got {tv[0]}, expected "
                                      f"{tv[1]})", _named(point))
        seen.append((args, tv))
    if not seen:
        return Equivalence(False, f"no point of {trials} could be evaluated")
    witness = _boundary_witness(seen, truth)
    if witness is not None:
        args, tv = witness
        return Equivalence(False, f"the truth values differ next to a boundary (got {tv[0]}, "
                                  f"expected {tv[1]})",
                           {s.name: float(v) for s, v in zip(syms, args)})
    return Equivalence(True, f"numerically equivalent at {len(seen)} points and next to the "
                             f"boundaries between them (seed {seed})")


def _boundary_witness(seen, truth, *, pairs: int = 12, steps: int = 48):
    """A point next to a boundary of either condition where the two truth values differ.

    Between two sampled points where one condition's truth value changes, bisection
    finds where it flips; the other condition must flip at the same place, so the
    points just either side of it are tested (the sampled points alone rarely fall
    between two nearby boundaries)."""
    for side in (0, 1):
        inside = [a for a, tv in seen if tv[side]]
        outside = [a for a, tv in seen if not tv[side]]
        for a, b in list(zip(inside, outside))[:pairs]:
            lo, hi = a, b                    # truth[side] is True at lo, False at hi
            for _ in range(steps):
                mid = (lo + hi) / 2
                tv = truth(mid)
                if tv is None:
                    break
                if tv[side]:
                    lo = mid
                else:
                    hi = mid
            for probe in (lo, hi):
                tv = truth(probe)
                if tv is not None and tv[0] != tv[1]:
                    return probe, tv
    return None


def _same_values(pairs, *, trials: int, seed: int, rtol: float) -> Equivalence:
    """Entry pairs (got, expected) of expressions equal: numeric screen, is_zero, numeric."""
    pairs = [(g, e) for g, e in pairs if g != e]
    if not pairs:
        return Equivalence(True, "identical")
    numeric = _opaque([x for pair in pairs for x in pair])
    syms = sorted(set().union(*(x.free_symbols for x in numeric)), key=lambda s: s.name)
    f = _evaluator(numeric, syms)

    def scan(n_points):
        n = 0
        for point, args in _points(syms, n_points, seed):
            try:
                vals = [complex(v) for v in f(*args)]
            except _SKIP:
                continue
            if not all(np.isfinite(v) for v in vals):
                continue
            n += 1
            for k in range(0, len(vals), 2):
                g, e = vals[k], vals[k + 1]
                if abs(g - e) > rtol * max(abs(g) + abs(e), 1.0):
                    return n, k // 2, point
        return n, None, None

    if f is not None:
        _, bad, point = scan(4)                    # a changed form fails at once
        if bad is not None:
            return Equivalence(False, _entry_text(pairs, bad) + "values differ", _named(point))
    if all(is_zero(g - e) for g, e in pairs):
        return Equivalence(True, "the difference simplifies to 0")
    if f is None:
        return Equivalence(False, "no symbolic proof, and the forms cannot be evaluated")
    n, bad, point = scan(trials)
    if bad is not None:
        return Equivalence(False, _entry_text(pairs, bad) + "values differ", _named(point))
    if n == 0:
        return Equivalence(False, f"no point of {trials} could be evaluated")
    return Equivalence(True, f"numerically equal at {n} points (seed {seed})")


def _opaque(exprs):
    """``exprs`` with each derivative and applied undefined function (``h1(S11, ...)``)
    replaced by a real symbol of its own, the same on every side, so they can be evaluated."""
    exprs = [sp.sympify(e) for e in exprs]
    swap: dict = {}
    for e in exprs:
        for atom in e.atoms(sp.Derivative):
            swap.setdefault(atom, sp.Symbol(f"opaque{len(swap)}", real=True))
    exprs = [e.xreplace(swap) for e in exprs]
    for e in exprs:
        for atom in e.atoms(AppliedUndef):
            swap.setdefault(atom, sp.Symbol(f"opaque{len(swap)}", real=True))
    return [e.xreplace(swap) for e in exprs]


def _entry_text(pairs, k) -> str:
    return "" if len(pairs) == 1 else f"entry {k + 1}: "


def equivalent_forms(got, expected, *, trials: int = 200, seed: int = 0,
                     rtol: float = 1e-9) -> Equivalence:
    """Whether two corrected forms are the same formula.

    - ``Eq(a, b)`` vs ``Eq(c, d)``: ``a − b`` equals ``c − d`` or ``d − c`` (terms may
      move between sides, sides may swap);
    - expressions, matrices (same shape), tuples: entry by entry, by difference;
    - inequalities and other Booleans: :func:`equivalent_conditions`.

    A difference is proved 0 by :func:`~dsclab.symbolic.checking.is_zero` after a
    4-point numeric screen; otherwise ``trials`` seeded points with relative
    tolerance ``rtol`` decide.

    Examples
    --------
    >>> x = sp.Symbol('x', real=True)
    >>> equivalent_forms(sp.Matrix([x**2 - 1]), sp.Matrix([(x - 1)*(x + 1)])).how
    'the difference simplifies to 0'
    >>> equivalent_forms(sp.Eq(x, 1), sp.Eq(1, x)).equal, equivalent_forms(x, 2*x).equal
    (True, False)
    """
    try:
        got, expected = _as_basic(got), _as_basic(expected)
    except (sp.SympifyError, TypeError) as exc:
        return Equivalence(False, f"not a SymPy object: {exc}")
    expected = align_symbols(expected, got)
    if got == expected:
        return Equivalence(True, "identical")
    options = dict(trials=trials, seed=seed, rtol=rtol)
    if isinstance(got, sp.Equality) and isinstance(expected, sp.Equality):
        dg, de = got.lhs - got.rhs, expected.lhs - expected.rhs
        if isinstance(dg, sp.MatrixBase) or isinstance(de, sp.MatrixBase):
            return equivalent_forms(dg, de, **options)
        same = _same_values([(dg, de)], **options)
        if same:
            return same
        swapped = _same_values([(dg, -de)], **options)
        return swapped if swapped else same
    if isinstance(got, sp.MatrixBase) and isinstance(expected, sp.MatrixBase):
        if got.shape != expected.shape:
            return Equivalence(False, f"shapes differ: {expected.shape} expected, got {got.shape}")
        return _same_values(list(zip(got, expected)), **options)
    if isinstance(got, sp.Tuple) and isinstance(expected, sp.Tuple):
        if len(got) != len(expected):
            return Equivalence(False, f"{len(expected)} parts expected, got {len(got)}")
        for k, (g, e) in enumerate(zip(got, expected)):
            part = equivalent_forms(g, e, **options)
            if not part:
                return Equivalence(False, f"part {k + 1}: {part.how}", part.point)
        return Equivalence(True, "every part is equivalent")
    if isinstance(got, Boolean) and isinstance(expected, Boolean):
        return equivalent_conditions(got, expected, trials=trials, seed=seed)
    if isinstance(got, sp.Expr) and isinstance(expected, sp.Expr):
        return _same_values([(got, expected)], **options)
    return Equivalence(False, f"different kinds: {type(expected).__name__} expected, "
                              f"got {type(got).__name__}")
