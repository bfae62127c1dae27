"""Intermediate signals of the design, as symbols.

The design of Section III-A is a chain of assignments (S11 := ..., α1 := ...,
h1 := ...).  Each intermediate signal is a real SymPy symbol declared here, and
its defining expression lives in the module of its equation.  The chain is
assembled in :mod:`dsclab.symbolic.controller`.

Examples
--------
>>> from dsclab.symbolic.signals import S11
>>> S11.is_real
True
"""

from __future__ import annotations

import sympy as sp

__all__ = [
    "S11", "S12", "Sb13", "S13", "alpha1", "alpha2", "h1", "h2",
    "xbar21", "xbar22", "x2fdot1", "x2fdot2", "S21", "S22",
    "xbar31", "xbar32", "x3fdot1", "x3fdot2", "S31", "S32",
    "ahat1dot", "ahat2dot", "ahat3dot", "ahat4dot", "y21", "y22", "y31", "y32",
]

S11, S12, Sb13, S13 = sp.symbols("S11 S12 Sbar13 S13", real=True)
alpha1, alpha2 = sp.symbols("alpha1 alpha2", real=True)
h1, h2 = sp.symbols("h1 h2", real=True)
xbar21, xbar22 = sp.symbols("xbar21 xbar22", real=True)
x2fdot1, x2fdot2 = sp.symbols("x2fdot1 x2fdot2", real=True)
S21, S22 = sp.symbols("S21 S22", real=True)
xbar31, xbar32 = sp.symbols("xbar31 xbar32", real=True)
x3fdot1, x3fdot2 = sp.symbols("x3fdot1 x3fdot2", real=True)
S31, S32 = sp.symbols("S31 S32", real=True)
ahat1dot, ahat2dot, ahat3dot, ahat4dot = sp.symbols(
    "ahat1dot ahat2dot ahat3dot ahat4dot", real=True)

#: Boundary-layer errors y2 = x2f − x̄2 (28) and y3 = x3f − x̄3 (29) of the stability analysis.
y21, y22, y31, y32 = sp.symbols("y21 y22 y31 y32", real=True)
