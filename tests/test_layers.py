"""The layers of dsclab: every import runs one way, and no module outgrows its concern.

symbolic ← design ← verify.sim ← verify.studies ← verify.report ← verify.run / verify.paper
(with its steps, verify.paper_steps, verify.paper_realism) ← verify.cli.  A module may import from its own layer and the layers before it, never
from a later one; lazy imports inside functions count as much as those at the top, and so
do module names in strings handed to ``importlib.import_module``.
"""

from __future__ import annotations

import ast
import re
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Folder of the repository → installed package name.
FOLDERS = {"symbolic": "dsclab.symbolic", "design": "dsclab.design", "verify": "dsclab.verify"}

#: Layers, lowest first: a module's layer is that of its longest matching prefix.
LAYERS = (
    ("dsclab.symbolic",),
    ("dsclab.design",),
    ("dsclab.verify", "dsclab.verify.sim"),
    ("dsclab.verify.studies",),
    ("dsclab.verify.report",),
    ("dsclab.verify.run", "dsclab.verify.paper", "dsclab.verify.paper_steps",
     "dsclab.verify.paper_realism"),
    ("dsclab.verify.cli",),
)

#: The hard limit of the brief (modules should stay under about 600 lines).
MAX_LINES = 800

_DOTTED = re.compile(r"^dsclab(\.[a-z_][a-z0-9_]*)+$")


def layer(module: str) -> int:
    """Index in :data:`LAYERS` of ``module`` (a dotted name inside ``dsclab``).

    >>> layer("dsclab.verify.studies.sweep"), layer("dsclab.verify"), layer("dsclab.design.x")
    (3, 2, 1)
    """
    best, found = -1, None
    for i, prefixes in enumerate(LAYERS):
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and len(p) > best:
                best, found = len(p), i
    if found is None:
        raise KeyError(f"{module} is in no layer")
    return found


def module_name(path: Path) -> tuple[str, bool]:
    """Installed dotted name of a source file, and whether it is a package ``__init__``."""
    rel = path.relative_to(ROOT).with_suffix("")
    parts = [FOLDERS[rel.parts[0]], *rel.parts[1:]]
    if parts[-1] == "__init__":
        return ".".join(parts[:-1]), True
    return ".".join(parts), False


def imports(source: str, module: str, *, is_package: bool) -> list[tuple[int, str]]:
    """(line, absolute module) of every dsclab import in ``source``, wherever it stands."""
    base = module.split(".") if is_package else module.split(".")[:-1]
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                pkg = base[:len(base) - node.level + 1]
                target = ".".join(pkg + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if node.module is None:   # "from . import x": x may be a module of the package
                found += [(node.lineno, f"{target}.{a.name}") for a in node.names]
            else:
                found.append((node.lineno, target))
        elif (isinstance(node, ast.Constant) and isinstance(node.value, str)
              and _DOTTED.match(node.value)):
            found.append((node.lineno, node.value))   # importlib.import_module("dsclab....")
    return [(line, name) for line, name in found if name.split(".")[0] == "dsclab"]


def violations(source: str, module: str, *, is_package: bool = False) -> list[str]:
    """Imports of ``source`` (as module ``module``) that run against :data:`LAYERS`."""
    own = layer(module)
    return [f"{module}:{line} imports {target} (layer {layer(target)} > {own})"
            for line, target in imports(source, module, is_package=is_package)
            if layer(target) > own]


def _sources() -> list[Path]:
    return sorted(p for folder in FOLDERS for p in (ROOT / folder).rglob("*.py"))


def test_every_import_runs_one_way():
    bad = []
    for path in _sources():
        name, is_pkg = module_name(path)
        bad += violations(path.read_text(encoding="utf-8"), name, is_package=is_pkg)
    assert not bad, "imports against the layer order:\n" + "\n".join(bad)


@pytest.mark.parametrize("module, source", [
    ("dsclab.verify.studies.sweep", "from ..cli.args import wants_progress\n"),
    ("dsclab.verify.sim.batch", "def f():\n    from ..studies.sweep import run_sweep\n"),
    ("dsclab.design.pcontrol", "def f():\n    from ..verify.sim.rollout import Rollout\n"),
    ("dsclab.symbolic.controller", "import dsclab.design.functions\n"),
    ("dsclab.verify.studies.checks", "import importlib\nimportlib.import_module('dsclab.verify.paper')\n"),
    ("dsclab.verify.report.figures", "from ..paper import run_paper\n"),
])
def test_a_backwards_import_is_caught(module, source):
    """The checker can fail: each of these runs against the order."""
    assert violations(source, module)


@pytest.mark.parametrize("module, source", [
    ("dsclab.verify.cli.sweep", "from ..studies.sweep import run_sweep\nfrom .args import Parser\n"),
    ("dsclab.verify.report.derivation", "from dsclab.verify.studies.complexity import complexity\n"),
    ("dsclab.verify.studies.montecarlo", "from .sensitivity import check_batchable\n"),
    ("dsclab.design.pcontrol", "from .compile import compiled\nfrom ..symbolic import signals\n"),
])
def test_forward_and_sideways_imports_pass(module, source):
    assert violations(source, module) == []


def test_relative_imports_resolve_from_packages_and_modules():
    assert imports("from . import sim\n", "dsclab.verify", is_package=True) == [(1, "dsclab.verify.sim")]
    assert imports("from ...design import x\n", "dsclab.verify.studies.sweep",
                   is_package=False) == [(1, "dsclab.design")]
    assert imports("from ..sim.lazy import f\n", "dsclab.verify.report", is_package=True) == [
        (1, "dsclab.verify.sim.lazy")]


def test_no_module_is_over_the_line_limit():
    long = {str(p.relative_to(ROOT)): n for p in _sources()
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_LINES}
    assert not long, f"modules over {MAX_LINES} lines: {long}"


def test_every_package_folder_is_installed():
    """A sub-package missing from pyproject.toml would be missing from the wheel."""
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
                 ["packages"])
    found = {module_name(p)[0] for p in _sources() if p.name == "__init__.py"}
    assert found | {"dsclab"} == listed   # "dsclab" is the repository root's __init__.py
    assert (ROOT / "__init__.py").is_file()


def test_library_modules_do_not_parse_command_lines():
    """argparse and exit statuses belong to dsclab.verify.cli."""
    offenders = []
    for path in _sources():
        name, is_pkg = module_name(path)
        if name.startswith("dsclab.verify.cli"):
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module] if isinstance(node, ast.ImportFrom) else [])
            if "argparse" in names:
                offenders.append(f"{name}:{node.lineno}")
    assert not offenders, f"argparse outside the CLI: {offenders}"
