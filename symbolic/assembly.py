"""Checks that the assembled controller chain is the controller the paper prints.

Each check takes one quantity of the chain (x̄2 of (14), ẋ2f of (16), S2 of
(17), x̄3 of (21), ẋ3f of (23), S3 of (24), u of (26), the adaptation laws
(15), (22), (27) and the Remark 6 alternatives) fully expanded into the
controller inputs by :func:`dsclab.symbolic.closed_loop.assemble`, and compares
it with the form typed from the paper in :mod:`dsclab.symbolic.printed`.

The printed α2 of (14) is an integral; dsclab's chain uses a closed form.  For
the symbolic comparison every printed integral
∫₀¹ cos(−arctan(X) + η Q) dη is replaced by the closed form of
:func:`~dsclab.symbolic.virtual_control.eq14_alpha2` at a = X, S13 = Q, which
check ``eq14-alpha2`` proves equal to the integral for every a, S13; the
seeded numeric stage instead evaluates the integral exactly,
(sin(Q − arctan X) + sin(arctan X))/Q (cos(arctan X) at Q = 0), so it does not
rely on that closed form.

Every check takes ``chain`` (keyword-only): the chain map ``symbol → definition``
to assemble (default :func:`~dsclab.symbolic.closed_loop.chain_map`), so a test
can hand it a mutated chain.

Examples
--------
>>> check_eq17_S2().verdict.value
'holds'
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np
import sympy as sp

from . import printed
from . import signals as sg
from .checking import Finding, Verdict, check
from .closed_loop import assemble
from .controller import CONTROLLER_INPUTS
from .symbols import ADAPTATION, k1, u1, u2, v_r
from .virtual_control import eq14_alpha2

__all__ = [
    "assembled", "close_alpha2", "evaluate_alpha2", "sample_inputs", "compare",
    "check_eq14_xbar2", "check_eq15_laws", "check_eq16_x2f", "check_eq17_S2",
    "check_eq21_xbar3", "check_eq22_law", "check_eq23_x3f", "check_eq24_S3", "check_eq26_u",
    "check_eq27_law", "check_remark6_laws", "RTOL", "TRIALS",
]

#: Relative tolerance of the numeric stage (mpmath at double precision, relative to max(|·|, 1)).
RTOL = 1e-9
#: Seeded trials of the numeric stage when no symbolic proof is found.
TRIALS = 40
_EXPAND_LIMIT = 400   # operations: larger differences go to the numeric stage unexpanded
_INPUTS = tuple(s for group in CONTROLLER_INPUTS.values() for s in group) + ADAPTATION


def assembled(symbols: Sequence[sp.Symbol], *, adaptation: str = "sigma",
              chain: Mapping | None = None) -> sp.Matrix:
    """The chain's definitions of ``symbols`` expanded into controller inputs, as a column.

    ``chain`` is a ``symbol → definition`` map in chain order (default
    :func:`~dsclab.symbolic.closed_loop.chain_map` of ``adaptation``); each entry is
    :func:`~dsclab.symbolic.closed_loop.assemble` of the symbol.

    Examples
    --------
    >>> assembled([sg.S21])[0]
    x21 - x2f1
    """
    return sp.Matrix([assemble(s, adaptation=adaptation, chain=chain) for s in symbols])


def _alpha2_parts(integral: sp.Integral) -> tuple[sp.Expr, sp.Expr]:
    """(X, Q) of a printed ∫₀¹ cos(−arctan X + η Q) dη."""
    (var, lo, hi), = integral.limits
    arg = integral.function.args[0]
    if not (isinstance(integral.function, sp.cos) and (lo, hi) == (0, 1)):
        raise ValueError(f"not the printed α2 of (14): {integral}")
    Q = sp.diff(arg, var)
    atans = list(sp.sympify(-arg.subs(var, 0)).atoms(sp.atan))
    if len(atans) != 1 or sp.expand(arg.subs(var, 0) + atans[0]) != 0:
        raise ValueError(f"not the printed α2 of (14): {integral}")
    return atans[0].args[0], Q


def close_alpha2(expr):
    """Replace each printed α2 integral by the closed form of check ``eq14-alpha2``.

    Examples
    --------
    >>> e = close_alpha2(printed.eq14_alpha2())
    >>> e.has(sp.Integral), e.has(sp.sinc)
    (False, True)
    """
    closed = eq14_alpha2()

    def rep(integral):
        X, Q = _alpha2_parts(integral)
        return closed.subs({sg.S12: X / (k1 * v_r), sg.S13: Q}, simultaneous=True)
    return _replace_integrals(expr, rep)


def evaluate_alpha2(expr):
    """Replace each printed α2 integral by its exact value, (sin(Q − arctan X) + sin(arctan X))/Q.

    The Q = 0 branch cos(arctan X) is kept as a Piecewise.

    Examples
    --------
    >>> evaluate_alpha2(printed.eq14_alpha2()).is_Piecewise
    True
    """
    def rep(integral):
        X, Q = _alpha2_parts(integral)
        phi = sp.atan(X)
        return sp.Piecewise(((sp.sin(Q - phi) + sp.sin(phi)) / Q, sp.Ne(Q, 0)),
                            (sp.cos(phi), True))
    return _replace_integrals(expr, rep)


def _replace_integrals(expr, rep):
    expr = sp.sympify(expr)
    return expr.xreplace({i: rep(i) for i in expr.atoms(sp.Integral)})


def sample_inputs(rng: np.random.Generator) -> dict[sp.Symbol, float]:
    """A realistic random point of the controller inputs and the Remark 6 constants.

    Positions in [−3, 3] m, angles in [−π, π], wheel velocities and x2f in
    [−5, 5] rad/s, currents and x3f in [−3, 3] A, v_r in [0.05, 1] m/s,
    ω_r, v̇_r in [−0.5, 0.5]; k_i in [0.5, 5], γ_j in [0.1, 5], σ_j, ν_j in
    [10⁻³, 0.1], τ in [0.01, 0.1], δ in [0.5, 2], â_max in [0.5, 5] and each â_j
    in [−0.3, 1.3]·â_max,j, so projection points fall on both sides of its bounds.

    Examples
    --------
    >>> p = sample_inputs(np.random.default_rng(0))
    >>> p[v_r] > 0, len(p)
    (True, 46)
    """
    ranges = {"x11": (-3, 3), "x12": (-3, 3), "x13": (-np.pi, np.pi),
              "x_r": (-3, 3), "y_r": (-3, 3), "theta_r": (-np.pi, np.pi),
              "v_r": (0.05, 1.0), "omega_r": (-0.5, 0.5), "vdot_r": (-0.5, 0.5)}
    groups = {"x2": (-5, 5), "x3": (-3, 3), "k": (0.5, 5), "gamma": (0.1, 5),
              "sigma": (1e-3, 0.1), "nu": (1e-3, 0.1), "tau": (0.01, 0.1),
              "delta": (0.5, 2), "ahat_max": (0.5, 5)}
    point: dict[sp.Symbol, float] = {}
    for s in sorted(_INPUTS, key=lambda s: s.name):
        name = s.name
        if name.startswith("ahat") and not name.startswith("ahat_max"):
            continue
        if name in ranges:
            lo, hi = ranges[name]
        else:
            key = next(k for k in ("ahat_max", "gamma", "sigma", "delta", "tau", "nu", "k",
                                   "x2", "x3") if name.startswith(k))
            lo, hi = groups[key]
        point[s] = float(rng.uniform(lo, hi))
    for j in range(1, 5):
        amax = point[sp.Symbol(f"ahat_max{j}", positive=True)]
        point[sp.Symbol(f"ahat{j}", real=True)] = float(rng.uniform(-0.3, 1.3) * amax)
    return point


class _Refuter:
    """point → whether some entry of lhs − rhs exceeds ``rtol`` relative to max(|·|, 1).

    Evaluated with mpmath at double precision (common subexpressions shared).
    """

    def __init__(self, lhs: sp.Matrix, rhs: sp.Matrix, rtol: float):
        self.syms = sorted((lhs.free_symbols | rhs.free_symbols), key=lambda s: s.name)
        self.exprs = [list(lhs), list(rhs)]
        self.rtol = rtol
        self.f = None

    def margin(self, point: Mapping[str, float]) -> float:
        """The largest relative difference of an entry at ``point`` (names → values)."""
        if self.f is None:            # compiled on first use: a proved check never pays for it
            self.f = sp.lambdify(self.syms, self.exprs, modules="mpmath", cse=True)
        a, b = self.f(*[point[s.name] for s in self.syms])
        return max(abs(complex(x) - complex(y)) / max(abs(complex(x)), abs(complex(y)), 1.0)
                   for x, y in zip(a, b))

    def __call__(self, point: Mapping[str, float]) -> bool:
        return self.margin(point) > self.rtol


def _same_condition(c1, c2) -> bool:
    """Whether two branch conditions are the same relations (up to orientation and order)."""
    def norm(rel):
        flip = {sp.LessThan: (sp.GreaterThan, -1), sp.StrictLessThan: (sp.StrictGreaterThan, -1),
                sp.GreaterThan: (sp.GreaterThan, 1), sp.StrictGreaterThan: (sp.StrictGreaterThan, 1),
                sp.Eq: (sp.Eq, 1), sp.Ne: (sp.Ne, 1)}
        kind, sign = flip[type(rel)]
        return kind, sign * (rel.lhs - rel.rhs)
    if isinstance(c1, sp.core.relational.Relational) and isinstance(c2, sp.core.relational.Relational):
        (k1_, d1), (k2_, d2) = norm(c1), norm(c2)
        return k1_ == k2_ and _reduces_to_zero(d1 - d2)
    if isinstance(c1, (sp.And, sp.Or)) and type(c1) is type(c2) and len(c1.args) == len(c2.args):
        rest = list(c2.args)
        for a in c1.args:
            hit = next((b for b in rest if _same_condition(a, b)), None)
            if hit is None:
                return False
            rest.remove(hit)
        return True
    return c1 == c2


def _reduces_to_zero(diff) -> bool:
    """Whether ``diff`` is 0 as built or after ``expand`` (both sides are the same algebra).

    Deliberately no ``simplify``/``Abs``: on the fully assembled expressions those
    take minutes; a difference they would be needed for falls to the numeric stage.
    """
    diff = sp.sympify(diff)
    if diff == 0:
        return True
    return sp.count_ops(diff) <= _EXPAND_LIMIT and sp.expand(diff) == 0


def _piecewise_unproved(lhs: sp.Piecewise, rhs) -> str | None:
    """Why two Piecewise laws are not proved equal branch by branch (None: proved)."""
    if not isinstance(rhs, sp.Piecewise):
        return "a Piecewise in the chain, not printed as one"
    if len(lhs.args) != len(rhs.args):
        return f"{len(lhs.args)} branches in the chain, {len(rhs.args)} printed"
    for i, ((v1, c1), (v2, c2)) in enumerate(zip(lhs.args, rhs.args)):
        if not _same_condition(c1, c2):
            return f"the condition of branch {i + 1} is not the printed relations"
        if not _reduces_to_zero(v1 - v2):
            return f"the value of branch {i + 1} does not reduce to the printed one"
    return None


def compare(chain_side: sp.Matrix, printed_side: sp.Matrix, *, what: str,
            seed: int = 0) -> Finding:
    """The chain's quantity against its printed form: symbolic first, then numeric.

    1. Symbolic: with α2 in closed form (:func:`close_alpha2`) every entry of the
       difference must reduce to 0 (Piecewise laws branch by branch: the same
       relations in each condition, values reducing to 0): ``holds``.
    2. Otherwise :data:`TRIALS` seeded points of :func:`sample_inputs`, with the
       printed α2 evaluated as the exact integral (:func:`evaluate_alpha2`): the
       first point whose relative difference exceeds :data:`RTOL` is the
       counterexample of ``refuted``; none gives ``numeric only``.

    Examples
    --------
    >>> x = printed.eq17_S2()
    >>> compare(x, x, what="S2").verdict.value
    'holds'
    >>> compare(x, x.T, what="S2").verdict.value
    'refuted'
    """
    chain_side, printed_side = sp.Matrix(chain_side), sp.Matrix(printed_side)
    if chain_side.shape != printed_side.shape:
        return Finding(Verdict.REFUTED, f"{what}: shapes differ, {chain_side.shape} in the chain, "
                                        f"{printed_side.shape} printed")
    exact = printed_side.applyfunc(evaluate_alpha2)
    closed = printed_side.applyfunc(close_alpha2)
    unproved, rows = [], []
    for i, (a, b) in enumerate(zip(chain_side, closed)):
        why = _piecewise_unproved(a, b) if isinstance(a, sp.Piecewise) else (
            None if _reduces_to_zero(a - b) else "the difference does not reduce to 0")
        if why is not None:
            unproved.append(f"entry {i + 1}: {why}")
            rows.append(i)
    # the numeric stage evaluates only the entries without a proof (compiling is the cost)
    pick = rows or range(len(chain_side))
    refutes = _Refuter(sp.Matrix([chain_side[i] for i in pick]),
                       sp.Matrix([exact[i] for i in pick]), RTOL)
    alpha = (" (α2's integral in the closed form proved by eq14-alpha2)"
             if printed_side.has(sp.Integral) else "")
    if not unproved:
        pw = " (Piecewise laws branch by branch)" if chain_side.has(sp.Piecewise) else ""
        return Finding(Verdict.HOLDS,
                       f"{what}: each of the {len(chain_side)} entries of the chain's form, "
                       f"assembled into the controller inputs, minus the printed form{alpha} "
                       f"reduces to 0{pw}", refutes=refutes)
    rng = np.random.default_rng(seed)
    worst, n = 0.0, 0
    names = sorted(s.name for s in chain_side.free_symbols | exact.free_symbols)
    for _ in range(TRIALS):
        point = {s.name: v for s, v in sample_inputs(rng).items()}
        try:
            margin = refutes.margin(point)
        except (ZeroDivisionError, ValueError, TypeError, OverflowError):
            continue
        if not np.isfinite(margin):            # not evaluable here: not evidence either way
            continue
        n += 1
        worst = max(worst, margin)
        if margin > RTOL:
            return Finding(Verdict.REFUTED,
                           f"{what}: {unproved[0]}; at the counterexample (seeded point {n}, "
                           f"seed {seed}) the chain's form and the printed one (α2 as the exact "
                           f"integral) differ by {margin:.3g} relative (> {RTOL:g})",
                           counterexample={k: point[k] for k in names}, refutes=refutes)
    if n < TRIALS // 2:                        # too few evaluable points to support anything
        return Finding(Verdict.ERROR, f"{what}: no symbolic proof ({'; '.join(unproved)}) and "
                                      f"only {n} of {TRIALS} seeded points could be evaluated",
                       refutes=refutes)
    return Finding(Verdict.NUMERIC_ONLY,
                   f"{what}: no symbolic proof ({'; '.join(unproved)}); {n} seeded points "
                   f"(seed {seed}) agree, worst relative difference {worst:.3g} ≤ {RTOL:g}",
                   refutes=refutes)


def _claim(q: str, eq: str) -> str:
    return (f"{q} of the chain, assembled into the controller inputs, is {q} as printed "
            f"in {eq}")


_METHOD = ("assemble the chain's rows into controller inputs (closed_loop.assemble); compare "
           "entry by entry with the form typed from the paper (symbolic.printed): seeded "
           "numeric screen with α2 as the exact integral, then the difference reduced to 0 "
           "with α2 in the closed form of eq14-alpha2")


@check("eq14-xbar2", claim=_claim("x̄2 = (h1 + h2, h1 − h2)", "(14) with h1, h2, α1, α2, S1"),
       method=_METHOD, order=14.3)
def check_eq14_xbar2(*, chain: Mapping | None = None) -> Finding:
    """x̄2 of the chain against (14).

    Examples
    --------
    >>> check_eq14_xbar2().verdict.value
    'holds'
    """
    return compare(assembled([sg.xbar21, sg.xbar22], chain=chain), printed.eq14_xbar2(),
                   what="x̄2 of (14)")


@check("eq15-laws", claim=_claim("(â̇1, â̇2)", "(15)"), method=_METHOD, order=15.1)
def check_eq15_laws(*, chain: Mapping | None = None) -> Finding:
    """The σ-modified laws of â1, â2 against (15).

    Examples
    --------
    >>> check_eq15_laws().verdict.value
    'holds'
    """
    return compare(assembled([sg.ahat1dot, sg.ahat2dot], chain=chain), printed.eq15_laws(),
                   what="(â̇1, â̇2) of (15)")


@check("eq16-x2f", claim=_claim("ẋ2f", "(16) (τ2 ẋ2f + x2f = x̄2, the rate under (19))"),
       method=_METHOD, order=16.1)
def check_eq16_x2f(*, chain: Mapping | None = None) -> Finding:
    """The filter rate ẋ2f of the chain against (16).

    Examples
    --------
    >>> check_eq16_x2f().verdict.value
    'holds'
    """
    return compare(assembled([sg.x2fdot1, sg.x2fdot2], chain=chain), printed.eq16_x2f_dot(),
                   what="ẋ2f of (16)")


@check("eq17-S2", claim=_claim("S2", "(17)"), method=_METHOD, order=17.1)
def check_eq17_S2(*, chain: Mapping | None = None) -> Finding:
    """S2 of the chain against (17).

    Examples
    --------
    >>> check_eq17_S2().verdict.value
    'holds'
    """
    return compare(assembled([sg.S21, sg.S22], chain=chain), printed.eq17_S2(), what="S2 of (17)")


@check("eq21-xbar3", claim=_claim("x̄3", "(21) with Φ1 of (19)"), method=_METHOD, order=21.1)
def check_eq21_xbar3(*, chain: Mapping | None = None) -> Finding:
    """x̄3 of the chain against (21).

    Examples
    --------
    >>> check_eq21_xbar3().verdict.value
    'holds'
    """
    return compare(assembled([sg.xbar31, sg.xbar32], chain=chain), printed.eq21_xbar3(),
                   what="x̄3 of (21)")


@check("eq22-law", claim=_claim("â̇3", "(22)"), method=_METHOD, order=22.1)
def check_eq22_law(*, chain: Mapping | None = None) -> Finding:
    """The σ-modified law of â3 against (22).

    Examples
    --------
    >>> check_eq22_law().verdict.value
    'holds'
    """
    return compare(assembled([sg.ahat3dot], chain=chain), sp.Matrix([printed.eq22_law()]),
                   what="â̇3 of (22)")


@check("eq23-x3f", claim=_claim("ẋ3f", "(23) (τ3 ẋ3f + x3f = x̄3, the rate under (20))"),
       method=_METHOD, order=23.1)
def check_eq23_x3f(*, chain: Mapping | None = None) -> Finding:
    """The filter rate ẋ3f of the chain against (23).

    Examples
    --------
    >>> check_eq23_x3f().verdict.value
    'holds'
    """
    return compare(assembled([sg.x3fdot1, sg.x3fdot2], chain=chain), printed.eq23_x3f_dot(),
                   what="ẋ3f of (23)")


@check("eq24-S3", claim=_claim("S3", "(24)"), method=_METHOD, order=24.1)
def check_eq24_S3(*, chain: Mapping | None = None) -> Finding:
    """S3 of the chain against (24).

    Examples
    --------
    >>> check_eq24_S3().verdict.value
    'holds'
    """
    return compare(assembled([sg.S31, sg.S32], chain=chain), printed.eq24_S3(), what="S3 of (24)")


@check("eq26-u", claim=_claim("u", "(26) with Φ2 of (20)"), method=_METHOD, order=26.1)
def check_eq26_u(*, chain: Mapping | None = None) -> Finding:
    """The control u of the chain against (26).

    Examples
    --------
    >>> check_eq26_u().verdict.value
    'holds'
    """
    return compare(assembled([u1, u2], chain=chain), printed.eq26_u(), what="u of (26)")


@check("eq27-law", claim=_claim("â̇4", "(27)"), method=_METHOD, order=27.1)
def check_eq27_law(*, chain: Mapping | None = None) -> Finding:
    """The σ-modified law of â4 against (27).

    Examples
    --------
    >>> check_eq27_law().verdict.value
    'holds'
    """
    return compare(assembled([sg.ahat4dot], chain=chain), sp.Matrix([printed.eq27_law()]),
                   what="â̇4 of (27)")


_LAWS = (sg.ahat1dot, sg.ahat2dot, sg.ahat3dot, sg.ahat4dot)


@check("remark6-laws", claim="the e-modification and projection laws of the chain (adaptation "
                             "\"e-mod\", \"projection\") are (15), (22), (27) with the σ-term "
                             "replaced as Remark 6 and dsclab define them",
       method=_METHOD + "; the projection's Piecewise branch by branch (conditions as the same "
                        "relations, values reduced to 0), its numeric points on both sides of "
                        "the bounds 0 and â_max",
       order=39.8)
def check_remark6_laws(*, chains: Mapping[str, Mapping] | None = None) -> Finding:
    """The Remark 6 laws of the chain against their printed forms.

    Parameters
    ----------
    chains
        ``kind → chain map`` for ``"e-mod"`` and/or ``"projection"``; a kind left
        out uses :func:`~dsclab.symbolic.closed_loop.chain_map` of that kind.

    Examples
    --------
    >>> check_remark6_laws().verdict.value
    'holds'
    """
    chains = dict(chains or {})
    parts = []
    for kind in ("e-mod", "projection"):
        chain = chains.get(kind)
        ours = assembled(_LAWS, adaptation=kind, chain=chain)
        f = compare(ours, printed.remark6_laws(kind), what=f"the {kind} laws")
        if f.verdict != Verdict.HOLDS:
            return f
        parts.append(f.evidence)
    return Finding(Verdict.HOLDS, "; ".join(parts))
