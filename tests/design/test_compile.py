"""Compilation cache: a second build does not recompile; the VM fall-back warns once."""

import casadi as ca
import pytest

from dsclab.design import compile as comp
from dsclab.design.errors import CompilerWarning


def _fn(c):
    x = ca.SX.sym("x")
    return ca.Function("f_test", [x], [c * x + ca.sin(x)])


def test_second_build_hits_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("DSCLAB_CACHE_DIR", str(tmp_path))
    a = comp.compiled([_fn(2.0)], tag="t")
    b = comp.compiled([_fn(2.0)], tag="t")
    assert a.native and not a.cached and a.compile_seconds > 0
    assert b.cached and b.compile_seconds == 0 and b.path == a.path
    assert float(b["f_test"](1.0)) == pytest.approx(2.0 + 0.8414709848078965, rel=1e-15)


def test_changed_expression_changes_the_key(tmp_path, monkeypatch):
    monkeypatch.setenv("DSCLAB_CACHE_DIR", str(tmp_path))
    a = comp.compiled([_fn(2.0)], tag="t")
    b = comp.compiled([_fn(2.5)], tag="t")
    assert a.key != b.key and not b.cached
    assert float(b["f_test"](0.0)) == 0.0


def test_no_compiler_falls_back_to_vm_and_warns_once(monkeypatch, tmp_path):
    monkeypatch.setenv("DSCLAB_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(comp, "find_compiler", lambda: None)
    monkeypatch.setattr(comp, "_warned", False)
    with pytest.warns(CompilerWarning, match="no C compiler"):
        lib = comp.compiled([_fn(2.0)], tag="t")
    assert not lib.native and lib.path is None
    assert float(lib["f_test"](0.5)) == pytest.approx(1.0 + 0.479425538604203, rel=1e-15)
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        comp.compiled([_fn(3.0)], tag="t")  # second time: silent


def test_compile_error_is_reported(tmp_path, monkeypatch):
    monkeypatch.setenv("DSCLAB_CACHE_DIR", str(tmp_path))
    with pytest.raises(RuntimeError, match="C compilation failed"):
        comp.compiled([_fn(4.0)], tag="t", cflags=("-O2", "-fPIC", "-shared", "-Wbogus-flag-x", "-Werror"))
