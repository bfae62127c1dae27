"""Hostile scenario names through ``dsclab codegen``: the C compiles, the name is never code.

Each name carries a payload that would declare a symbol containing ``dsc_evil`` if
it escaped its comment.  After preprocessing (comments removed) no generated
source may still contain the marker, every source compiles under the strict
flags (``-Werror`` also rejects ``/*`` inside a comment and trigraphs), and the
built library exports no ``dsc_evil`` symbol.
"""

import dataclasses
import subprocess

import pytest

from dsclab.design import Scenario
from dsclab.design.codegen import render
from dsclab.design.usertext import c_comment
from dsclab.design.compile import find_compiler
from dsclab.verify.cli import main
from dsclab.verify.sim.cbuild import EXTRA_CFLAGS, STRICT_CFLAGS, build

MARK = "dsc_evil"

#: name → what it tries (every one would put ``dsc_evil...`` into the C code).
HOSTILE = {
    "comment closer + constructor": (
        "x */ __attribute__((constructor)) static void dsc_evil_ctor(void) "
        "{ (void)0; } /* y"),
    "newline + include": 'x\n#include "dsc_evil.h"\nint dsc_evil_nl;',
    "backslash-newline": "x \\\n*/ int dsc_evil_splice; /*",
    "trigraph ??/ splice": "x ??/\n*/ int dsc_evil_tri; /*",
    "trigraph ??/ at the end": "*/ int dsc_evil_tri_end; /* ??/",
    "NUL and controls": "x\x00\r\x1b[31m */ int dsc_evil_nul; /*\x7f",
    "non-ASCII, bidi override": "ü\u202e */ int dsc_evil_u; /* \u2028 \U0001F600",
    "template placeholders": "@PHYS@ @SCENARIO@ */ int dsc_evil_tpl; /*",
    "markdown/html": "<script>alert(1)</script> **x** [a](javascript:1) */ int dsc_evil_md;",
    "trailing backslash": "x */ int dsc_evil_bs; /* \\",
}


def _cc():
    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler found (set CC or install gcc)")
    return cc


def _hostile(name: str) -> Scenario:
    return dataclasses.replace(Scenario.paper(), name=name,
                               description=f"{name} description */ int dsc_evil_desc; /*",
                               assumptions=(name,))


def _code_after_preprocessing(cc: str, path) -> str:
    """The C of ``path`` with comments removed (``-E``), system headers left out."""
    proc = subprocess.run([cc, "-std=c99", "-E", "-P", "-I", str(path.parent), str(path)],
                          capture_output=True, text=True, check=True)
    return proc.stdout


@pytest.mark.parametrize("kind", sorted(HOSTILE))
def test_hostile_name_stays_inside_comments_through_the_cli(kind, tmp_path, capsys):
    cc = _cc()
    toml = tmp_path / "hostile.toml"
    _hostile(HOSTILE[kind]).to_toml(toml)
    assert Scenario.load(toml).name == HOSTILE[kind]   # accepted as a name, unchanged
    out = tmp_path / "c"
    assert main(["codegen", "--scenario", str(toml), "--out", str(out), "--harness"]) == 0
    capsys.readouterr()
    banner = (out / "dsc_controller.c").read_text(encoding="utf-8").splitlines()[0]
    assert f"'{c_comment(HOSTILE[kind])}'" in banner
    for path in sorted(out.glob("*.[ch]")):
        assert path.read_text(encoding="utf-8").isascii(), path.name
        code = _code_after_preprocessing(cc, path)
        assert MARK not in code, f"{path.name}: user text became code"
    # -Werror: a stray /* inside a comment or a trigraph would be a warning.
    for path in sorted(out.glob("*.c")):
        subprocess.run([cc, *STRICT_CFLAGS, *EXTRA_CFLAGS, "-fsyntax-only", "-I", str(out),
                        str(path)], check=True, capture_output=True, text=True)
    readme = (out / "README.md").read_text(encoding="utf-8")
    assert "<script>" not in readme and "](javascript" not in readme
    assert readme.splitlines()[0].startswith("# DSC controller in C (scenario ")


def test_constructor_payload_is_not_in_the_built_library(tmp_path):
    """The issue's case: the built library has no constructor from the name."""
    _cc()
    g = render(_hostile(HOSTILE["comment closer + constructor"]), harness=True)
    for n, text in g.files.items():
        (tmp_path / n).write_text(text, encoding="utf-8")
    built = build(tmp_path)
    nm = subprocess.run(["nm", "-C", str(built.shared_object)], capture_output=True,
                        text=True)
    if nm.returncode != 0:
        pytest.skip(f"nm failed: {nm.stderr.strip()}")
    assert MARK not in nm.stdout
    run = subprocess.run([str(built.harness), str(tmp_path / "out.csv")], capture_output=True,
                         text=True, cwd=tmp_path, timeout=60)
    assert run.returncode == 0 and MARK not in run.stdout + run.stderr


def test_distinct_hostile_names_give_distinct_banners():
    banners = {render(_hostile(n)).files["dsc_controller.c"].splitlines()[0]
               for n in ("a\nb", "a\rb", "a */ b", "a * / b")}
    assert len(banners) == 4
