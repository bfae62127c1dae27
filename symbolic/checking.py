"""The machinery of ``dsclab check``: verdicts, findings, the registry of checks.

A *check* is a small function named after the claim it checks
(``check_eq36`` for (36), ``check_remark4`` for Remark 4), living in the
module of the thing it checks.  It is registered with :func:`check`, which
records its id, the claim in words and the method, and returns a
:class:`Finding` (what the project expects of it — verdict, condition,
corrected form, counterexample — is recorded in ``symbolic/expected.toml``,
:mod:`dsclab.symbolic.expected`):

- ``holds`` — proved symbolically (an identity reduced to 0, or an inequality
  whose slack is written as a sum of manifestly non-negative terms);
- ``holds if`` — true only under a condition the check derives and names;
- ``refuted`` — false, with a counterexample anyone can plug in;
- ``numeric only`` — no symbolic proof, supported by N seeded trials;
- ``misprint`` — the printed statement differs from what the derivation gives;
  the finding carries the corrected form.

Every check takes the expression it checks as a keyword-only argument whose
default is the paper's statement, so a test can hand it a mutated expression
and see the verdict change.

Examples
--------
>>> import sympy as sp
>>> x = sp.Symbol('x', real=True)
>>> identity(sp.sin(x)**2 + sp.cos(x)**2, sp.Integer(1)).verdict
<Verdict.HOLDS: 'holds'>
>>> f = identity(sp.sin(2*x), 2*sp.sin(x))
>>> f.verdict, sorted(f.counterexample)
(<Verdict.REFUTED: 'refuted'>, ['x'])
"""

from __future__ import annotations

import enum
import time
import traceback
from dataclasses import dataclass, field, replace
from typing import Callable, Iterable, Mapping, Sequence

import numpy as np
import sympy as sp

from .refutation import any_entry, differs_at, identity_refutes, slack_refutes

__all__ = [
    "Verdict", "Finding", "CheckSpec", "CheckResult", "REGISTRY", "check", "run_check",
    "execute_check",
    "is_zero", "identity", "matrix_identity", "nonnegative_certificate", "inequality",
    "sample_point", "differs_at",
    "evaluate", "fmt",
]


class Verdict(str, enum.Enum):
    """What a check found."""

    HOLDS = "holds"
    HOLDS_IF = "holds if"
    REFUTED = "refuted"
    NUMERIC_ONLY = "numeric only"
    MISPRINT = "misprint"
    ERROR = "error"          # the check itself raised: always a mismatch


@dataclass(frozen=True)
class Finding:
    """The outcome of one check, before timing and registry data are attached.

    Parameters
    ----------
    verdict
        One of :class:`Verdict`.
    evidence
        What was computed, in one or a few sentences (the certificate, the
        simplified difference, N trials and the worst margin, ...).
    condition
        For ``holds if``: the condition, in words and formulas.
    counterexample
        For ``refuted`` (and a ``holds if`` whose condition is necessary):
        symbol name → value; plain numbers that anyone can plug in.
    corrected
        For ``misprint``: the corrected statement.
    condition_expr
        The formula part of ``condition`` as a SymPy Boolean (a relational, or
        ``And``/``Or`` of them): what ``dsclab check`` compares with the expected
        condition by symbolic equivalence.
    corrected_expr
        The corrected form as a SymPy object (an ``Eq``, a matrix, ...), compared the same way.
    refutes
        ``point → bool``: whether a point (symbol name → value) violates the claim.
        ``dsclab check`` re-evaluates the expected counterexample with it.

    Examples
    --------
    >>> Finding(Verdict.HOLDS, "simplify(lhs - rhs) = 0").verdict.value
    'holds'
    """

    verdict: Verdict
    evidence: str
    condition: str | None = None
    counterexample: Mapping[str, float] | None = None
    corrected: str | None = None
    condition_expr: sp.Basic | None = None
    corrected_expr: sp.Basic | None = None
    refutes: Callable[[Mapping[str, float]], bool] | None = field(default=None, compare=False,
                                                                  repr=False)


@dataclass(frozen=True)
class CheckSpec:
    """A registered check: what it claims and which verdict the project expects.

    Examples
    --------
    >>> spec = REGISTRY.get('eq11')
    >>> spec is None or spec.func.__name__ == 'check_eq11'
    True
    """

    id: str
    claim: str
    method: str
    order: float
    func: Callable[..., Finding]

    @property
    def expect(self) -> Verdict | None:
        """The verdict recorded for this id in ``symbolic/expected.toml`` (None: no record)."""
        from .expected import expected_for   # expected.py imports this module
        rec = expected_for(self.id)
        return None if rec is None else rec.verdict


@dataclass(frozen=True)
class CheckResult:
    """A finding with its registry data, the time it took and its differences from the record.

    ``differences`` is what :func:`~dsclab.symbolic.expected.compare` found
    against the check's record in ``symbolic/expected.toml`` (:func:`run_check`
    fills it); ``None`` for a result built by hand and never compared, in
    which case :attr:`as_expected` falls back to the verdict alone.

    Examples
    --------
    >>> r = CheckResult('x', 'c', 'm', Verdict.HOLDS, Verdict.HOLDS, 'e')
    >>> r.as_expected, r.to_dict()['verdict']
    (True, 'holds')
    """

    id: str
    claim: str
    method: str
    verdict: Verdict
    expect: Verdict | None
    evidence: str
    condition: str | None = None
    counterexample: Mapping[str, float] | None = None
    corrected: str | None = None
    seconds: float = 0.0
    condition_expr: sp.Basic | None = None
    corrected_expr: sp.Basic | None = None
    refutes: Callable[[Mapping[str, float]], bool] | None = field(default=None, compare=False,
                                                                  repr=False)
    differences: tuple | None = None

    @property
    def as_expected(self) -> bool:
        """Whether the result matches its record: no differences (verdict, condition,
        corrected form, counterexample)."""
        if self.differences is None:
            return self.verdict == self.expect
        return not self.differences

    def compared(self, expected) -> "CheckResult":
        """This result with ``expect`` and ``differences`` taken from the record
        ``expected`` (an :class:`~dsclab.symbolic.expected.Expected`, or None when
        the check has no record)."""
        from .expected import compare   # expected.py imports this module
        return replace(self, expect=None if expected is None else expected.verdict,
                       differences=compare(expected, self))

    def to_dict(self) -> dict:
        """JSON-ready dict: id, claim, method, verdict, expected, condition,
        condition_formula, counterexample, corrected, corrected_formula, evidence,
        seconds, differences (a list of ``{field, expected, got, note}``)."""
        return {
            "id": self.id, "claim": self.claim, "method": self.method,
            "verdict": self.verdict.value,
            "expected": None if self.expect is None else self.expect.value,
            "condition": self.condition,
            "condition_formula": None if self.condition_expr is None
            else sp.sstr(self.condition_expr).replace("\n", ""),
            "counterexample": None if self.counterexample is None else dict(self.counterexample),
            "corrected": self.corrected,
            "corrected_formula": None if self.corrected_expr is None
            else sp.sstr(self.corrected_expr).replace("\n", ""),
            "evidence": self.evidence,
            "seconds": round(self.seconds, 4),
            "differences": [d.to_dict() for d in self.differences or ()],
        }


#: Every registered check, by id (filled when the check modules are imported;
#: :func:`dsclab.verify.studies.checks.registry` imports them all).
REGISTRY: dict[str, CheckSpec] = {}


def check(id: str, *, claim: str, method: str, order: float):
    """Register a check function under ``id``.

    The function must be named ``check_<id>`` with ``-`` written ``_``, so that
    one grep for the id finds it.

    Parameters
    ----------
    id
        The paper's label: ``eq36``, ``eq19-bound``, ``remark4``, ``assumption3``.
    claim
        The claim in words (the table's second column).
    method
        How it is checked (symbolic simplification, certificate, counterexample...).
    order
        Position in the paper, for the table (roughly the equation number).

    Examples
    --------
    >>> @check('demo-1', claim='1 = 1', method='trivial', order=0)
    ... def check_demo_1():
    ...     return identity(sp.Integer(1), sp.Integer(1))
    >>> run_check(REGISTRY.pop('demo-1')).verdict.value
    'holds'
    """
    def register(func: Callable[..., Finding]) -> Callable[..., Finding]:
        want = "check_" + id.replace("-", "_")
        if func.__name__ != want:
            raise NameError(f"check {id!r} must be a function named {want}, not {func.__name__}")
        if id in REGISTRY and REGISTRY[id].func.__qualname__ != func.__qualname__:
            raise KeyError(f"check id {id!r} registered twice")
        REGISTRY[id] = CheckSpec(id, claim, method, float(order), func)
        return func

    return register


def execute_check(spec: CheckSpec, **overrides) -> CheckResult:
    """Run one check, timed, without comparing it with its record (``differences`` None).

    A check that raises gets the verdict ``error`` with the exception as evidence.

    Examples
    --------
    >>> spec = CheckSpec('z', 'claim', 'm', 0, lambda: 1 / 0)
    >>> execute_check(spec).verdict.value
    'error'
    """
    t0 = time.perf_counter()
    try:
        finding = spec.func(**overrides)
    except Exception as exc:  # a crashing check is reported, never hidden
        tb = traceback.extract_tb(exc.__traceback__)[-1]
        finding = Finding(Verdict.ERROR,
                          f"{type(exc).__name__}: {exc} (at {tb.name}, line {tb.lineno})")
    seconds = time.perf_counter() - t0
    return CheckResult(spec.id, spec.claim, spec.method, finding.verdict, None,
                       finding.evidence, finding.condition, finding.counterexample,
                       finding.corrected, seconds, finding.condition_expr,
                       finding.corrected_expr, finding.refutes)


def run_check(spec: CheckSpec, **overrides) -> CheckResult:
    """Run one check (with optional keyword overrides of what it checks), timed, and
    compare it with its record in ``symbolic/expected.toml``.

    A check that raises gets the verdict ``error`` with the exception as evidence;
    a check without a record gets the difference ``record``.

    Examples
    --------
    >>> spec = CheckSpec('z', 'claim', 'm', 0, lambda: 1 / 0)
    >>> r = run_check(spec)
    >>> r.verdict.value, [d.field for d in r.differences]
    ('error', ['record'])
    """
    from .expected import expected_for   # expected.py imports this module
    return execute_check(spec, **overrides).compared(expected_for(spec.id))


# --------------------------------------------------------------------------
# helpers shared by the checks
# --------------------------------------------------------------------------

def fmt(expr) -> str:
    """Compact one-line text of an expression for evidence strings.

    Examples
    --------
    >>> fmt(sp.Symbol('a') * 2)
    '2*a'
    """
    return sp.sstr(expr, full_prec=False)


def is_zero(expr: sp.Expr) -> bool:
    """Whether ``expr`` reduces to 0 symbolically (cheap transformations first).

    Tries, in order, ``expand``, ``cancel``, ``expand_trig`` + ``cancel``,
    ``trigsimp`` and ``simplify``; returns False when none of them gets to 0
    (which is not a proof that it is non-zero).

    Examples
    --------
    >>> x = sp.Symbol('x')
    >>> is_zero((x + 1)**2 - x**2 - 2*x - 1), is_zero(x)
    (True, False)
    """
    expr = sp.sympify(expr)
    if expr == 0:
        return True
    for step in (sp.expand, sp.cancel,
                 lambda e: sp.cancel(sp.expand_trig(e)),
                 lambda e: sp.cancel(sp.expand(sp.trigsimp(e))),
                 sp.simplify):
        try:
            expr = step(expr)
        except (TypeError, ValueError, NotImplementedError):  # pragma: no cover
            continue
        if expr == 0:
            return True
    return False


def sample_point(symbols: Iterable[sp.Symbol], rng: np.random.Generator, *,
                 positive=(0.2, 3.0), real=(-2.0, 2.0)) -> dict[sp.Symbol, float]:
    """A random point: positive symbols in ``positive``, others in ``real``.

    Examples
    --------
    >>> a, b = sp.Symbol('a', positive=True), sp.Symbol('b', real=True)
    >>> p = sample_point([a, b], np.random.default_rng(0))
    >>> p[a] > 0
    True
    """
    point = {}
    for s in sorted(symbols, key=lambda s: s.name):
        lo, hi = positive if s.is_positive else real
        point[s] = float(rng.uniform(lo, hi))
    return point


def evaluate(expr: sp.Expr, point: Mapping[sp.Symbol, float]) -> float:
    """``expr`` at ``point`` in double precision (NaN when not finite or complex).

    Examples
    --------
    >>> x = sp.Symbol('x')
    >>> evaluate(x**2, {x: 3.0})
    9.0
    """
    val = sp.sympify(expr).xreplace({k: sp.Float(v, 30) for k, v in point.items()}).evalf(30)
    try:
        out = complex(val)
    except TypeError:
        return float("nan")
    return out.real if abs(out.imag) <= 1e-12 * max(1.0, abs(out.real)) else float("nan")


def _numeric_identity(diff: sp.Expr, scale: sp.Expr, *, trials: int, seed: int,
                      rtol: float, sampler=None) -> tuple[dict | None, float, int]:
    """Seeded random trials of diff == 0; returns (counterexample, worst, n)."""
    rng = np.random.default_rng(seed)
    syms = sorted(diff.free_symbols | scale.free_symbols, key=lambda s: s.name)
    f = sp.lambdify(syms, [diff, scale], modules="mpmath")
    worst, n = 0.0, 0
    for _ in range(trials):
        point = sampler(rng) if sampler else sample_point(syms, rng)
        try:
            d, s = (complex(v) for v in f(*[point[x] for x in syms]))
        except (ZeroDivisionError, ValueError, TypeError, OverflowError):
            continue
        if not (np.isfinite(d) and np.isfinite(s)):
            continue
        n += 1
        margin = abs(d) / max(abs(s), 1.0)
        worst = max(worst, margin)
        if margin > rtol:
            return {x.name: point[x] for x in syms}, margin, n
    return None, worst, n


def identity(lhs, rhs, *, trials: int = 200, seed: int = 0, rtol: float = 1e-9,
             sampler=None, what: str = "lhs − rhs") -> Finding:
    """Check ``lhs == rhs``: symbolically, else by seeded random trials.

    Returns ``holds`` when :func:`is_zero` reduces the difference to 0;
    ``refuted`` with the first random point where the relative difference
    exceeds ``rtol``; ``numeric only`` (N trials, worst margin) otherwise.
    The finding's ``refutes`` applies the same test, ``|lhs − rhs| > rtol ·
    max(|lhs| + |rhs|, 1)``, at a point given as symbol name → value (False when
    the point lacks a symbol or the expressions cannot be evaluated there).

    Examples
    --------
    >>> x = sp.Symbol('x', positive=True)
    >>> identity(sp.sqrt(x**2), x).verdict.value
    'holds'
    >>> f = identity(sp.sin(2*x), 2*sp.sin(x))
    >>> f.refutes(f.counterexample), f.refutes({'x': 0.0}), f.refutes({})
    (True, False, False)
    """
    diff = sp.sympify(lhs) - sp.sympify(rhs)
    scale = sp.Abs(sp.sympify(lhs)) + sp.Abs(sp.sympify(rhs))
    refutes = identity_refutes(diff, scale, rtol)
    if diff != 0 and diff.free_symbols:   # cheap screen: a false identity fails at once
        cex, worst, _ = _numeric_identity(diff, scale, trials=4, seed=seed, rtol=rtol,
                                          sampler=sampler)
        if cex is not None:
            return Finding(Verdict.REFUTED,
                           f"{what} does not vanish: relative difference {worst:.3g} at the "
                           f"counterexample (seed {seed})", counterexample=cex, refutes=refutes)
    if is_zero(diff):
        return Finding(Verdict.HOLDS, f"{what} simplifies to 0", refutes=refutes)
    cex, worst, n = _numeric_identity(diff, scale, trials=trials, seed=seed, rtol=rtol,
                                      sampler=sampler)
    if cex is not None:
        return Finding(Verdict.REFUTED,
                       f"{what} does not vanish: relative difference {worst:.3g} at the "
                       f"counterexample (seed {seed})", counterexample=cex, refutes=refutes)
    return Finding(Verdict.NUMERIC_ONLY,
                   f"no symbolic proof; {n} seeded random trials (seed {seed}), worst "
                   f"relative difference {worst:.3g} ≤ {rtol:g}", refutes=refutes)


def matrix_identity(lhs: sp.Matrix, rhs: sp.Matrix, **options) -> Finding:
    """:func:`identity` entry by entry; the first entry that fails decides.

    Examples
    --------
    >>> x = sp.Symbol('x')
    >>> matrix_identity(sp.Matrix([x, 2*x]), sp.Matrix([x, x + x])).verdict.value
    'holds'
    """
    lhs, rhs = sp.Matrix(lhs), sp.Matrix(rhs)
    if lhs.shape != rhs.shape:
        return Finding(Verdict.REFUTED, f"shapes differ: {lhs.shape} vs {rhs.shape}",
                       refutes=lambda point: True)
    weakest, refutes = None, any_entry(lhs, rhs, options.get("rtol", 1e-9))
    for idx in range(len(lhs)):
        i, j = divmod(idx, lhs.shape[1])
        f = identity(lhs[idx], rhs[idx], what=f"entry ({i + 1},{j + 1}) of lhs − rhs", **options)
        if f.verdict == Verdict.REFUTED:
            return replace(f, refutes=refutes)
        if f.verdict == Verdict.NUMERIC_ONLY:
            weakest = f
    if weakest is not None:
        return replace(weakest, refutes=refutes)
    return Finding(Verdict.HOLDS, f"every entry of lhs − rhs ({lhs.shape[0]}×{lhs.shape[1]}) "
                                  "simplifies to 0", refutes=refutes)


def nonnegative_certificate(slack: sp.Expr, terms: Sequence[sp.Expr], *,
                            what: str = "slack") -> tuple[bool, str]:
    """Verify ``slack == Σ terms`` symbolically and each term is manifestly ≥ 0.

    A term counts as manifestly non-negative when SymPy's assumptions prove it
    (e.g. ``k*(a - b)**2`` with ``k`` positive and ``a, b`` real).

    Returns
    -------
    ok, text
        Whether the certificate is valid, and a sentence saying why (not).

    Examples
    --------
    >>> a, b = sp.symbols('a b', real=True)
    >>> nonnegative_certificate(a**2 + b**2 - 2*a*b, [(a - b)**2])[0]
    True
    >>> nonnegative_certificate(a**2 - b**2, [(a - b)**2])[0]
    False
    """
    rest = sp.expand(sp.sympify(slack) - sp.Add(*terms))
    if not is_zero(rest):
        return False, f"{what} − Σ certificate terms = {fmt(rest)} ≠ 0"
    bad = [t for t in terms if not sp.sympify(t).is_nonnegative]
    if bad:
        return False, f"certificate term {fmt(bad[0])} is not manifestly ≥ 0"
    return True, (f"{what} = Σ of {len(terms)} manifestly non-negative terms "
                  f"({'; '.join(fmt(t) for t in terms[:4])}{'; …' if len(terms) > 4 else ''})")



def _domain(s: sp.Symbol, box: float) -> tuple[float, float]:
    if s.is_positive:
        return (0.05, box)
    if s.is_nonnegative:
        return (0.0, box)
    return (-box, box)


def inequality(slack: sp.Expr, *, certificate: Sequence[sp.Expr] | None = None,
               relations: Mapping[sp.Expr, sp.Expr] | None = None,
               numeric_subs: Mapping[sp.Symbol, sp.Expr] | None = None,
               trials: int = 400, seed: int = 0, box: float = 3.0, atol: float = 1e-9,
               what: str = "slack") -> Finding:
    """Check ``slack ≥ 0`` for every value of its symbols (within their assumptions).

    1. With a ``certificate`` (terms whose sum is the slack, each manifestly
       non-negative, equality checked modulo ``relations`` — e.g.
       ``{n**2: a**2 + b**2}`` for a norm symbol ``n``): ``holds``.
    2. Otherwise seeded random trials in ``[-box, box]`` (``[0, box]`` for
       non-negative symbols) followed by bounded local minimisation (L-BFGS-B)
       from the best points: a negative slack below ``-atol`` is ``refuted``
       with that point, else ``numeric only`` with N and the smallest slack.
       ``numeric_subs`` replaces dependent symbols (a norm by its square root
       formula) before the numeric stage.

    The finding's ``refutes`` says whether a point (symbol name → value) has
    slack < −atol (False when the point lacks a symbol or the slack cannot be
    evaluated there).

    Examples
    --------
    >>> a, b = sp.symbols('a b', real=True)
    >>> inequality(a**2 + b**2 - 2*a*b, certificate=[(a - b)**2]).verdict.value
    'holds'
    >>> f = inequality(a**2 - a*b)
    >>> f.verdict.value, f.refutes(f.counterexample), f.refutes({'a': 1.0, 'b': 0.0})
    ('refuted', True, False)
    """
    slack = sp.sympify(slack)
    expr = slack.subs(numeric_subs) if numeric_subs else slack
    refutes = slack_refutes(expr, atol)
    why = ""
    if certificate is not None:
        rest = sp.expand(slack - sp.Add(*certificate))
        for pattern, value in (relations or {}).items():
            rest = sp.expand(rest.subs(pattern, value))
        bad = [t for t in certificate if not sp.sympify(t).is_nonnegative]
        if is_zero(rest) and not bad:
            shown = "; ".join(fmt(t) for t in certificate[:3])
            return Finding(Verdict.HOLDS,
                           f"certificate: {what} = Σ of {len(certificate)} manifestly "
                           f"non-negative terms ({shown}{'; …' if len(certificate) > 3 else ''})"
                           + (" modulo " + ", ".join(f"{fmt(k)} = {fmt(v)}"
                                                     for k, v in relations.items())
                              if relations else ""), refutes=refutes)
        why = ("certificate rejected: " + (f"{what} − Σ terms = {fmt(rest)}" if not is_zero(rest)
                                           else f"term {fmt(bad[0])} not manifestly ≥ 0") + "; ")
    syms = sorted(expr.free_symbols, key=lambda s: s.name)
    if not syms:                                   # a constant: its sign decides
        val = float(expr)
        if val >= -atol:
            return Finding(Verdict.HOLDS, why + f"{what} is the constant {fmt(expr)} ≥ 0",
                           refutes=refutes)
        return Finding(Verdict.REFUTED, why + f"{what} is the constant {fmt(expr)} < 0",
                       counterexample={}, refutes=refutes)
    f = sp.lambdify(syms, expr, modules="numpy")
    bounds = [_domain(s, box) for s in syms]
    rng = np.random.default_rng(seed)
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    pts = rng.uniform(lo, hi, size=(trials, len(syms)))
    with np.errstate(all="ignore"):
        vals = np.array([float(f(*p)) for p in pts])
    vals[~np.isfinite(vals)] = np.inf
    best_i = int(np.argmin(vals))
    best_x, best_v = pts[best_i], vals[best_i]
    n = trials
    if best_v >= -atol:
        from scipy.optimize import minimize
        for i in np.argsort(vals)[:8]:
            res = minimize(lambda x: float(f(*x)), pts[i], method="L-BFGS-B",
                           bounds=bounds, options={"maxiter": 400})
            n += 1
            if np.isfinite(res.fun) and res.fun < best_v:
                best_x, best_v = res.x, float(res.fun)
            if best_v < -atol:
                break
    if best_v < -atol:
        cex = {s.name: float(v) for s, v in zip(syms, best_x)}
        return Finding(Verdict.REFUTED, why + f"{what} = {best_v:.4g} < 0 at the counterexample "
                       f"({n} seeded trials and local minimisations, seed {seed})",
                       counterexample=cex, refutes=refutes)
    return Finding(Verdict.NUMERIC_ONLY, why + f"no symbolic certificate; {trials} seeded random "
                   f"trials + {n - trials} local minimisations (seed {seed}): smallest {what} "
                   f"{best_v:.3g} ≥ −{atol:g}", refutes=refutes)
