"""SymPy → CasADi translator.

:func:`lambdify_casadi` is SymPy's ``lambdify`` with a printer and module map
for ``casadi.SX``/``casadi.MX``.  Three details matter and are tested:

* **numbers survive exactly** — floats are printed with ``repr(float)``
  (round-trip exact), rationals as ``p/q`` in true division;
* **branches** — ``Piecewise`` becomes nested ``if_else`` and ``And``/``Or``/
  ``Not`` become ``logic_*`` (Python's ``if``/``and`` cannot act on symbols);
* **sinc** is evaluated through a Taylor branch near zero, so removable
  singularities such as α2 of (14) stay finite and differentiable.

Functions that are not in the module map are refused up front with
:class:`TranslationError`, never left to fail at call time.

Examples
--------
>>> import casadi as ca, sympy as sp
>>> x = sp.Symbol('x')
>>> f = lambdify_casadi([x], [sp.Float(0.2613) * sp.sinc(x)])
>>> X = ca.SX.sym('X')
>>> float(ca.substitute(f(X)[0], X, 0))
0.2613
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence

import casadi as ca
import sympy as sp
from sympy.printing.lambdarepr import LambdaPrinter

__all__ = ["TranslationError", "CasadiPrinter", "MODULE_MAP", "lambdify_casadi",
           "translate_chain", "casadi_sinc"]


class TranslationError(TypeError):
    """An expression uses a function the CasADi module map does not cover."""


def casadi_sinc(x):
    """sin(x)/x with the removable singularity at 0 filled in smoothly.

    Below |x| < 1e-4 a Taylor polynomial is used (truncation error < 1e-27);
    the division branch is fed a safe argument there so that neither the value
    nor any derivative becomes NaN.

    Examples
    --------
    >>> import casadi as ca
    >>> float(casadi_sinc(ca.DM(0.0)))
    1.0
    """
    small = ca.fabs(x) < 1e-4
    x_safe = ca.if_else(small, 1.0, x)
    taylor = 1 - x**2 / 6 + x**4 / 120
    # sin(x) itself (not sin(x_safe)), so that a sin(x) elsewhere is shared with it
    return ca.if_else(small, taylor, ca.sin(x) / x_safe)


#: Name printed by :class:`CasadiPrinter` → the CasADi callable it resolves to.
MODULE_MAP: dict[str, object] = {
    "sin": ca.sin, "cos": ca.cos, "tan": ca.tan,
    "asin": ca.asin, "acos": ca.acos, "atan": ca.atan, "atan2": ca.atan2,
    "sinh": ca.sinh, "cosh": ca.cosh, "tanh": ca.tanh,
    "exp": ca.exp, "log": ca.log, "sqrt": ca.sqrt,
    "fabs": ca.fabs, "sign": ca.sign, "fmin": ca.fmin, "fmax": ca.fmax,
    "if_else": ca.if_else, "logic_and": ca.logic_and, "logic_or": ca.logic_or,
    "logic_not": ca.logic_not, "sinc": casadi_sinc, "pi": ca.pi,
}

_SUPPORTED = (
    sp.sin, sp.cos, sp.tan, sp.asin, sp.acos, sp.atan, sp.atan2, sp.sinh,
    sp.cosh, sp.tanh, sp.exp, sp.log, sp.Abs, sp.sign, sp.Min, sp.Max,
    sp.Piecewise, sp.sinc,
)


class CasadiPrinter(LambdaPrinter):
    """Prints SymPy expressions as Python source over the names of :data:`MODULE_MAP`."""

    printmethod = "_casadicode"

    def _module_format(self, fqn, register=True):
        # 'math.sin' -> 'sin': every name resolves through MODULE_MAP.
        return fqn.split(".")[-1]

    def _print_Float(self, expr):
        return repr(float(expr))

    def _print_Rational(self, expr):
        return f"({int(expr.p)}/{int(expr.q)})"

    def _print_Half(self, expr):
        return "0.5"

    def _print_Pi(self, expr):
        return "pi"

    def _print_NumberSymbol(self, expr):
        # E, EulerGamma, GoldenRatio, Catalan, ...: their nearest double, exactly
        return repr(float(expr))

    def _print_Exp1(self, expr):
        return repr(float(expr))

    def _refuse(self, expr):
        raise TranslationError(f"the constant {expr} has no finite CasADi translation")

    _print_Infinity = _print_NegativeInfinity = _print_ComplexInfinity = _refuse
    _print_NaN = _print_ImaginaryUnit = _refuse

    def _print_Abs(self, expr):
        return f"fabs({self._print(expr.args[0])})"

    def _print_sign(self, expr):
        return f"sign({self._print(expr.args[0])})"

    def _print_sinc(self, expr):
        return f"sinc({self._print(expr.args[0])})"

    def _print_Min(self, expr):
        return self._fold("fmin", expr.args)

    def _print_Max(self, expr):
        return self._fold("fmax", expr.args)

    def _fold(self, name, args):
        out = self._print(args[0])
        for a in args[1:]:
            out = f"{name}({out}, {self._print(a)})"
        return out

    def _print_And(self, expr):
        return self._fold("logic_and", expr.args)

    def _print_Or(self, expr):
        return self._fold("logic_or", expr.args)

    def _print_Not(self, expr):
        return f"logic_not({self._print(expr.args[0])})"

    def _print_BooleanTrue(self, expr):
        return "1"

    def _print_BooleanFalse(self, expr):
        return "0"

    def _print_Piecewise(self, expr):
        *pieces, (last, last_cond) = expr.args
        if last_cond != sp.true:
            raise TranslationError("Piecewise without a final 'True' branch cannot be translated")
        out = self._print(last)
        for value, cond in reversed(pieces):
            out = f"if_else({self._print(cond)}, {self._print(value)}, {out})"
        return out

    def _print_Function(self, expr):
        name = type(expr).__name__
        if name not in MODULE_MAP:
            raise TranslationError(f"function {name!r} has no CasADi translation")
        return f"{name}({', '.join(self._print(a) for a in expr.args)})"


def _check_supported(exprs: Iterable[sp.Basic]) -> None:
    for e in exprs:
        for f in sp.sympify(e).atoms(sp.Function):
            if not isinstance(f, _SUPPORTED):
                raise TranslationError(
                    f"function {type(f).__name__!r} has no CasADi translation "
                    f"(supported: {', '.join(sorted(c.__name__ for c in _SUPPORTED))})")
        if sp.sympify(e).has(sp.Integral, sp.Derivative):
            raise TranslationError("unevaluated Integral/Derivative cannot be translated")


def lambdify_casadi(args: Sequence[sp.Symbol], exprs: Sequence[sp.Expr]) -> Callable[..., list]:
    """Compile ``exprs`` into a Python function of ``args`` that builds CasADi expressions.

    Parameters
    ----------
    args
        The symbols, in the order the returned function takes them.
    exprs
        Scalar SymPy expressions.

    Returns
    -------
    callable
        ``f(*values) -> list`` of CasADi expressions (one per ``exprs`` entry);
        ``values`` may be ``SX``, ``MX``, ``DM`` or floats.

    Examples
    --------
    >>> import casadi as ca, sympy as sp
    >>> x, y = sp.symbols('x y')
    >>> f = lambdify_casadi([x, y], [sp.Piecewise((x, x < y), (y, True))])
    >>> float(f(ca.DM(1.0), ca.DM(2.0))[0])
    1.0
    """
    exprs = [sp.sympify(e) for e in exprs]
    _check_supported(exprs)
    return sp.lambdify(list(args), exprs, modules=[MODULE_MAP], printer=CasadiPrinter,
                       cse=False, docstring_limit=0)


def translate_chain(chain, env: Mapping[sp.Symbol, object]) -> dict:
    """Translate an ordered chain of ``(symbol, expr)`` definitions, in order.

    Parameters
    ----------
    chain
        Objects with ``.symbol`` and ``.expr`` (e.g. :class:`dsclab.symbolic.Definition`).
    env
        CasADi values of every input symbol the chain uses.

    Returns
    -------
    dict
        ``env`` extended by the CasADi value of every defined symbol.

    Examples
    --------
    >>> import casadi as ca, sympy as sp
    >>> from types import SimpleNamespace as D
    >>> a, b, x = sp.symbols('a b x')
    >>> out = translate_chain([D(symbol=a, expr=2*x), D(symbol=b, expr=a + 1)], {x: ca.DM(3)})
    >>> float(out[b])
    7.0
    """
    values = dict(env)
    for definition in chain:
        free = sorted(definition.expr.free_symbols, key=lambda s: s.name)
        missing = [s for s in free if s not in values]
        if missing:
            raise TranslationError(
                f"{definition.symbol} uses {', '.join(map(str, missing))} before it is defined")
        f = lambdify_casadi(free, [definition.expr])
        values[definition.symbol] = f(*[values[s] for s in free])[0]
    return values
