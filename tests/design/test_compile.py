"""Compilation cache: a second build does not recompile; the VM fall-back warns once."""

import hashlib
import os
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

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
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        comp.compiled([_fn(3.0)], tag="t")  # second time: silent


def test_compile_error_is_reported(tmp_path, monkeypatch):
    monkeypatch.setenv("DSCLAB_CACHE_DIR", str(tmp_path))
    with pytest.raises(RuntimeError, match="C compilation failed"):
        comp.compiled([_fn(4.0)], tag="t", cflags=("-O2", "-fPIC", "-shared", "-Wbogus-flag-x", "-Werror"))


# --------------------------------------------------------------------------------------
# the cache verifies what it loads, cleans up after killed compiles, and falls back
# --------------------------------------------------------------------------------------

_CHILD = textwrap.dedent("""
    import casadi as ca
    from dsclab.design.compile import compiled
    x = ca.SX.sym("x")
    lib = compiled([ca.Function("f_test", [x], [2.0 * x + ca.sin(x)])], tag="t")
    print(lib.cached, lib.repaired, lib.path.name, float(lib["f_test"](1.0)))
""")


def _child(cache, **env):
    """Load the test library in a fresh interpreter (a bus error kills the child, not pytest)."""
    full = {**os.environ, "DSCLAB_CACHE_DIR": str(cache), **env}
    return subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True,
                          env=full, timeout=120, check=False)


@pytest.fixture
def fresh_cache_state(monkeypatch):
    """Forget which cache directories this process has looked at, and whether it warned."""
    monkeypatch.setattr(comp, "_state", comp._CacheState())
    for name in ("DSCLAB_CACHE_DIR", "XDG_CACHE_HOME"):
        monkeypatch.delenv(name, raising=False)


def test_entry_name_carries_the_sha256_of_its_bytes(tmp_path, monkeypatch):
    monkeypatch.setenv("DSCLAB_CACHE_DIR", str(tmp_path))
    lib = comp.compiled([_fn(2.0)], tag="t")
    digest = lib.path.stem.rsplit("-", 1)[1]
    assert digest == hashlib.sha256(lib.path.read_bytes()).hexdigest()
    assert lib.path.name == f"t-{lib.key}-{digest}.so"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([lib.path.name, f"t-{lib.key}.c"])


def test_a_truncated_entry_is_rebuilt_not_loaded(tmp_path):
    first = _child(tmp_path)
    assert first.returncode == 0, first.stderr
    (lib,) = tmp_path.glob("t-*.so")
    lib.write_bytes(lib.read_bytes()[: lib.stat().st_size // 2])   # a damaged entry
    second = _child(tmp_path)
    assert second.returncode == 0, (second.returncode, second.stderr)   # not a bus error
    cached, repaired, name, value = second.stdout.split()
    assert (cached, repaired, name) == ("False", "1", lib.name)
    assert float(value) == pytest.approx(2.0 + 0.8414709848078965, rel=1e-15)  # the same C code
    assert "damaged" in second.stderr and len(second.stderr.splitlines()) == 1
    assert _child(tmp_path).stdout.split()[:2] == ["True", "0"]        # and trusted again


def test_a_checksum_less_entry_is_rebuilt(tmp_path, monkeypatch):
    monkeypatch.setenv("DSCLAB_CACHE_DIR", str(tmp_path))
    lib = comp.compiled([_fn(2.0)], tag="t")
    legacy = tmp_path / f"t-{lib.key}.so"          # the layout before checksums
    os.replace(lib.path, legacy)
    again = comp.compiled([_fn(2.0)], tag="t")
    assert not again.cached and again.repaired == 1 and not legacy.exists()
    assert again.path == lib.path


def test_stale_temporaries_of_killed_compiles_are_removed(tmp_path, monkeypatch):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    key = "0" * 20
    now = time.time()
    files = {  # name -> (age in s, removed?)
        f"t-{key}.{dead.pid}.c": (2 * comp.STALE_SECONDS, True),
        f"t-{key}.{dead.pid}.so.tmp": (2 * comp.STALE_SECONDS, True),
        f"u-{key}.{dead.pid}.c": (comp.STALE_SECONDS / 4, False),         # may be starting up
        f"t-{key}.{os.getpid()}.so.tmp": (2 * comp.STALE_SECONDS, False),  # a live process's
        f"t-{key}.{os.getpid()}.c": (2 * comp.ABANDONED_SECONDS, True),   # abandoned anyway
        f"t-{key}.c": (2 * comp.ABANDONED_SECONDS, False),                # a kept source
    }
    for name, (age, _) in files.items():
        (tmp_path / name).write_text("")
        os.utime(tmp_path / name, (now - age, now - age))
    removed = {p.name for p in comp.remove_stale_temporaries(tmp_path, now=now)}
    assert removed == {name for name, (_, gone) in files.items() if gone}
    assert {p.name for p in tmp_path.iterdir()} == {n for n, (_, g) in files.items() if not g}
    # and a compile that misses the cache cleans up too
    monkeypatch.setenv("DSCLAB_CACHE_DIR", str(tmp_path))
    (tmp_path / f"t-{key}.{dead.pid}.c").write_text("")
    os.utime(tmp_path / f"t-{key}.{dead.pid}.c", (now - 1e4, now - 1e4))
    comp.compiled([_fn(7.0)], tag="t")
    assert not (tmp_path / f"t-{key}.{dead.pid}.c").exists()


def test_concurrent_cold_cache_runs_all_load_a_valid_entry(tmp_path):
    env = {**os.environ, "DSCLAB_CACHE_DIR": str(tmp_path)}
    procs = [subprocess.Popen([sys.executable, "-c", _CHILD], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=env) for _ in range(3)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert [p.returncode for p in procs] == [0, 0, 0], [e for _, e in outs]
    for lib in tmp_path.glob("t-*.so"):
        assert lib.stem.rsplit("-", 1)[1] == hashlib.sha256(lib.read_bytes()).hexdigest()
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.count(".") > 1]   # *.<pid>.c, ...
    assert not leftovers


@pytest.mark.parametrize("where", ["under a file", "a file"])
def test_unusable_cache_dir_falls_back_to_a_temporary_one_with_one_warning(
        tmp_path, monkeypatch, fresh_cache_state, where):
    (tmp_path / "f").write_text("")
    bad = tmp_path / "f" / "cache" if where == "under a file" else tmp_path / "f"
    monkeypatch.setenv("DSCLAB_CACHE_DIR", str(bad))
    with pytest.warns(comp.CacheWarning, match="cannot be used") as record:
        a = comp.compiled([_fn(2.0)], tag="t")
        b = comp.compiled([_fn(2.5)], tag="t")
    assert len(record) == 1 and "DSCLAB_CACHE_DIR" in str(record[0].message)
    assert a.native and b.native and a.path.parent == b.path.parent != bad
    assert comp.cache_dir() == a.path.parent


def test_read_only_cache_dir_falls_back(tmp_path, monkeypatch, fresh_cache_state):
    """A directory that exists but refuses new files (a read-only mount, as root ignores modes)."""
    real_mkstemp = comp.tempfile.mkstemp

    def refusing(*args, dir=None, **kw):
        if dir is not None and Path(dir) == tmp_path:
            raise OSError(30, "Read-only file system")
        return real_mkstemp(*args, dir=dir, **kw)
    monkeypatch.setattr(comp.tempfile, "mkstemp", refusing)
    monkeypatch.setenv("DSCLAB_CACHE_DIR", str(tmp_path))
    with pytest.warns(comp.CacheWarning, match="read-only file system"):
        lib = comp.compiled([_fn(2.0)], tag="t")
    assert lib.native and lib.path.parent != tmp_path


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a mode-0500 directory anyway")
def test_mode_read_only_cache_dir_falls_back(tmp_path, monkeypatch, fresh_cache_state):
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o500)
    monkeypatch.setenv("DSCLAB_CACHE_DIR", str(ro))
    with pytest.warns(comp.CacheWarning, match="permission denied"):
        assert comp.compiled([_fn(2.0)], tag="t").native


def test_home_unset_falls_back_and_the_directory_goes_at_exit(tmp_path):
    env = {k: v for k, v in os.environ.items()
           if k not in ("HOME", "DSCLAB_CACHE_DIR", "XDG_CACHE_HOME")}
    code = _CHILD + ("import dsclab.design.compile as c, os\n"
                     "assert os.environ['DSCLAB_CACHE_DIR'] == str(c.cache_dir())  # for workers\n"
                     "print(c.cache_dir())\n")
    proc = subprocess.run([sys.executable, "-W", "default", "-c", code], capture_output=True,
                          text=True, env=env, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "CacheWarning: HOME is not set" in proc.stderr
    assert proc.stderr.count("CacheWarning") == 1
    used = proc.stdout.split()[-1]
    assert proc.stdout.split()[2].startswith("t-") and not os.path.exists(used)


def test_no_writable_directory_at_all_runs_the_vm_with_one_warning(tmp_path, monkeypatch,
                                                                   fresh_cache_state):
    (tmp_path / "f").write_text("")
    monkeypatch.setenv("DSCLAB_CACHE_DIR", str(tmp_path / "f" / "cache"))

    def no_tmp(*args, **kw):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(comp.tempfile, "mkdtemp", no_tmp)
    with pytest.warns(comp.CacheWarning, match="virtual machine") as record:
        lib = comp.compiled([_fn(2.0)], tag="t")
        comp.compiled([_fn(3.0)], tag="t")
    assert len(record) == 1 and not lib.native and lib.path is None
    assert float(lib["f_test"](0.5)) == pytest.approx(1.0 + 0.479425538604203, rel=1e-15)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        comp.cache_dir()   # asked again: silent
