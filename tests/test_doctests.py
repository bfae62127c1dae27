"""Run the Examples sections of every dsclab module as doctests.

Modules are imported by their installed names (``dsclab.symbolic.…``), so the
examples see the same objects a user does.
"""

import doctest
import importlib
import pkgutil

import pytest

PACKAGES = ("dsclab.symbolic", "dsclab.design", "dsclab.verify")

#: Not modules to import: the report's notebook source runs the whole derivation when executed.
NOT_MODULES = ("dsclab.verify.report.derivation",)


def _modules():
    names = ["dsclab"]   # the top-level package: __version__
    for pkg_name in PACKAGES:
        pkg = importlib.import_module(pkg_name)
        names.append(pkg_name)
        names += [m.name for m in pkgutil.walk_packages(pkg.__path__, prefix=f"{pkg_name}.")
                  if m.name not in NOT_MODULES]
    return names


def test_the_walk_reaches_sub_packages():
    """Sub-packages (dsclab.verify.sim, ...) and their modules are walked, the notebook source is not."""
    names = _modules()
    assert {"dsclab.verify.sim", "dsclab.verify.sim.rollout", "dsclab.verify.cli.sweep"} <= set(names)
    assert not set(NOT_MODULES) & set(names)


@pytest.mark.parametrize("name", _modules())
def test_doctests(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
                             verbose=False, report=True)
    assert result.failed == 0, f"{result.failed} doctest(s) failed in {name}"


def test_every_module_has_examples():
    """Every public module documents itself with at least one runnable example."""
    finder = doctest.DocTestFinder()
    missing = [n for n in _modules()
               if not any(t.examples for t in finder.find(importlib.import_module(n)))]
    assert not missing, f"modules without doctest examples: {missing}"
