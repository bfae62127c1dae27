r"""The LaTeX of dsclab's formulas, with the paper's names for its symbols.

Used by the derivation report (:mod:`dsclab.verify.report.notebook` re-exports
both functions) and by the check cache, which keeps the LaTeX of each check's
condition next to its result (:mod:`dsclab.verify.studies.check_cache`).

Examples
--------
>>> latex(sp.Symbol('x2fdot1')), latex(sp.Symbol('ahat3_dot'))
('\\dot{x}_{2f1}', '\\dot{\\hat{a}}_{3}')
"""

from __future__ import annotations

import re
from typing import Any

import sympy as sp

__all__ = ["latex", "latex_name"]


_NAME_RULES: tuple[tuple[re.Pattern, str], ...] = (
    (re.compile(r"^x([23])fdot(\d)$"), r"\\dot{x}_{\1f\2}"),
    (re.compile(r"^x([23])f(\d)$"), r"x_{\1f\2}"),
    (re.compile(r"^ahat(\d)dot$"), r"\\dot{\\hat{a}}_{\1}"),
    (re.compile(r"^ahat_max(\d)$"), r"\\hat{a}_{\\max,\1}"),
    (re.compile(r"^iadot_(\d)$"), r"\\dot{i}_{a\1}"),
    (re.compile(r"^y_dot_(\d)$"), r"\\dot{y}_{\1}"),
)


def latex_name(name: str) -> str | None:
    """The LaTeX of a symbol name that SymPy would print badly, else ``None``.

    Filter states ``x2f1`` → x_{2f1}, their rates ``x2fdot1`` → ẋ_{2f1},
    ``ahat1dot`` → the rate of â1, and any ``<name>_dot`` → the dot over
    ``<name>``'s own LaTeX.

    Examples
    --------
    >>> latex_name('x3f2'), latex_name('S21_dot'), latex_name('x21') is None
    ('x_{3f2}', '\\\\dot{S}_{21}', True)
    >>> latex_name('x2fdot1_dot')
    '\\\\ddot{x}_{2f1}'
    """
    for pattern, repl in _NAME_RULES:
        if pattern.match(name):
            return pattern.sub(repl, name)
    if name.endswith("_dot") and len(name) > 4:
        base = name[:-4]
        inner = latex_name(base) or sp.latex(sp.Symbol(base))
        if inner.startswith(r"\dot{") and inner.count("{") >= 1:
            return r"\ddot{" + inner[len(r"\dot{"):]
        head, sep, sub = inner.partition("_")
        return r"\dot{" + head + "}" + sep + sub
    return None


def latex(expr: Any) -> str:
    """``sympy.latex`` of ``expr`` with the paper's names for dsclab's symbols.

    Examples
    --------
    >>> latex(sp.Symbol('x2f1') + sp.Symbol('v_r'))
    'v_{r} + x_{2f1}'
    """
    expr = sp.sympify(expr)
    names = {}
    for s in getattr(expr, "free_symbols", ()):
        if isinstance(s, sp.Symbol):
            lat = latex_name(s.name)
            if lat is not None:
                names[s] = lat
    return sp.latex(expr, symbol_names=names)
