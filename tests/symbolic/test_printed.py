"""Tests of :mod:`dsclab.symbolic.printed`, the paper's printed forms of the assembled controller.

The module is the deliberate second statement of the controller: it must not
import the chain's building blocks, and no module of design/ or verify/ may
import it (or the checks built on it) directly — only the check registry does,
by module name.  Every printed form is in controller inputs only.
"""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from dsclab.symbolic import printed
from dsclab.symbolic.controller import CONTROLLER_INPUTS
from dsclab.symbolic.symbols import ADAPTATION

ROOT = Path(printed.__file__).resolve().parents[1]
BUILDING_BLOCKS = {"error_surfaces", "virtual_control", "filters", "control_law", "adaptation",
                   "regressors", "controller", "closed_loop", "backstepping"}


def _imported_modules(path: Path) -> set[str]:
    """Every module an import statement of ``path`` names (relative ones by their last parts)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            names.add(base)
            names.update(f"{base}.{a.name}" if base else a.name for a in node.names)
    return names


def test_printed_imports_no_building_block():
    tree = ast.parse(Path(printed.__file__).read_text(encoding="utf-8"))
    modules = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    modules |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert modules == {"__future__", "sympy", "symbols"}, modules   # symbols only, no chain part
    parts = {p for m in _imported_modules(Path(printed.__file__)) for p in m.split(".")}
    assert not parts & BUILDING_BLOCKS


@pytest.mark.parametrize("folder", ["design", "verify"])
def test_no_numeric_module_imports_printed(folder):
    for path in sorted((ROOT / folder).rglob("*.py")):
        parts = {p for m in _imported_modules(path) for p in m.split(".")}
        assert not parts & {"printed", "assembly"}, path.relative_to(ROOT)


_INPUTS = {s for group in CONTROLLER_INPUTS.values() for s in group} | set(ADAPTATION)
_FORMS = ["eq10_S1", "eq12_S13", "eq13_alpha1", "eq14_xbar2", "eq15_laws", "eq16_x2f_dot",
          "eq17_S2", "eq19_Phi1", "eq21_xbar3", "eq22_law", "eq23_x3f_dot", "eq23_x3f_initial",
          "eq24_S3", "eq20_Phi2", "eq26_u", "eq27_law"]


@pytest.mark.parametrize("name", _FORMS)
def test_printed_forms_are_in_controller_inputs(name):
    expr = getattr(printed, name)()
    assert expr.free_symbols <= _INPUTS, sorted(map(str, expr.free_symbols - _INPUTS))


@pytest.mark.parametrize("kind", printed.PRINTED_KINDS)
def test_remark6_forms_are_in_controller_inputs(kind):
    assert printed.remark6_laws(kind).free_symbols <= _INPUTS


def test_unknown_kind_raises():
    with pytest.raises(ValueError):
        printed.remark6_laws("sigma-mod")


def test_alpha2_integral_by_quadrature(rng):
    """The printed α2 at random points, by Gauss–Legendre in numpy, against its exact value."""
    from dsclab.symbolic.assembly import evaluate_alpha2, sample_inputs
    nodes, weights = np.polynomial.legendre.leggauss(40)
    S12 = printed.eq10_S1()[1]
    S13 = printed.eq12_S13()
    a = printed.k1 * S12 * printed.v_r
    exact = evaluate_alpha2(printed.eq14_alpha2())
    for _ in range(5):
        p = sample_inputs(rng)
        phi = math.atan(float(a.xreplace(p)))
        s13 = float(S13.xreplace(p))
        quad = float(np.sum(weights / 2 * np.cos(-phi + (nodes + 1) / 2 * s13)))
        np.testing.assert_allclose(float(exact.xreplace(p).evalf()), quad, rtol=1e-12)  # 40 nodes: exact to rounding
