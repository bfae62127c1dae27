"""Compile CasADi Functions to native code with the system C compiler, cached on disk.

:func:`compiled` generates C for a set of Functions (CasADi's code
generator), hashes the source together with the compiler command and the
CasADi version, builds a shared library into the cache directory unless one
with that hash exists, and loads it back with ``casadi.external``.  A second
run therefore does not recompile.  Without a C compiler, the Functions are
returned as they are (CasADi's virtual machine) and a
:class:`~dsclab.design.errors.CompilerWarning` is issued once.

The cache directory is ``$DSCLAB_CACHE_DIR``, else ``$XDG_CACHE_HOME/dsclab``,
else ``~/.cache/dsclab``.

Examples
--------
>>> import casadi as ca
>>> x = ca.SX.sym('x')
>>> lib = compiled([ca.Function('sq', [x], [x * x])], tag='doctest')
>>> float(lib['sq'](3.0))
9.0
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import casadi as ca

from .errors import CompilerWarning

__all__ = ["CompiledLibrary", "compiled", "cache_dir", "find_compiler", "CFLAGS"]

#: Flags for the shared library of a simulation (no fast-math: results stay IEEE-exact).
CFLAGS = ("-O3", "-fPIC", "-shared")
_warned = False


def cache_dir() -> Path:
    """Where compiled libraries are kept (created on demand)."""
    env = os.environ.get("DSCLAB_CACHE_DIR")
    if env:
        base = Path(env)
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        base = (Path(xdg) if xdg else Path.home() / ".cache") / "dsclab"
    base.mkdir(parents=True, exist_ok=True)
    return base


def find_compiler() -> str | None:
    """The C compiler: ``$CC`` if set, else the first of cc, gcc, clang on PATH."""
    cc = os.environ.get("CC")
    if cc:
        return shutil.which(cc)
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return path
    return None


@dataclass
class CompiledLibrary:
    """Functions loaded from one shared library (or VM fall-backs), by name.

    Attributes
    ----------
    functions : dict
        name → ``casadi.Function``.
    path : Path or None
        The shared library, or None in VM mode.
    native : bool
        Whether the functions run as compiled code.
    compile_seconds : float
        Time spent generating and compiling in this process (0 on a cache hit).
    cached : bool
        True when the library came from the cache.
    """

    functions: dict
    path: Path | None
    native: bool
    compile_seconds: float = 0.0
    cached: bool = False
    key: str = ""
    source: Path | None = field(default=None, repr=False)

    def __getitem__(self, name: str) -> ca.Function:
        return self.functions[name]


def compiled(functions: Sequence[ca.Function], *, tag: str, cflags: Sequence[str] = CFLAGS,
             force_vm: bool = False) -> CompiledLibrary:
    """Compile ``functions`` into one cached shared library and load them back.

    Parameters
    ----------
    functions
        CasADi Functions with distinct names.
    tag
        Short name used in the file names (``<tag>-<hash>.so``).
    cflags
        Compiler flags.
    force_vm
        Skip compilation and use CasADi's virtual machine.

    Returns
    -------
    CompiledLibrary
    """
    global _warned
    t0 = time.perf_counter()
    cc = None if force_vm else find_compiler()
    if cc is None:
        if not force_vm and not _warned:
            warnings.warn("no C compiler found (set CC or install gcc): running CasADi's virtual "
                          "machine, which is much slower", CompilerWarning, stacklevel=2)
            _warned = True
        return CompiledLibrary({f.name(): f for f in functions}, None, native=False)

    with tempfile.TemporaryDirectory() as tmp:
        cname = f"{tag}.c"
        gen = ca.CodeGenerator(cname, {"with_header": False, "verbose": False})
        for f in functions:
            gen.add(f)
        gen.generate(tmp + os.sep)
        source = Path(tmp, cname).read_text()
        h = hashlib.sha256()
        for part in (source, cc, " ".join(cflags), ca.__version__):
            h.update(part.encode())
            h.update(b"\0")
        key = h.hexdigest()[:20]
        cache = cache_dir()
        lib = cache / f"{tag}-{key}.so"
        src = cache / f"{tag}-{key}.c"
        cached = lib.exists()
        if not cached:
            # per-process source and output, renamed into place: concurrent processes
            # compiling the same library never read or load a half-written file
            own_src = cache / f"{tag}-{key}.{os.getpid()}.c"
            own_src.write_text(source)
            partial = cache / f"{tag}-{key}.{os.getpid()}.so.tmp"
            cmd = [cc, *cflags, str(own_src), "-o", str(partial), "-lm"]
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode != 0:
                raise RuntimeError(f"C compilation failed ({' '.join(cmd)}):\n{proc.stderr[-2000:]}")
            os.replace(own_src, src)
            os.replace(partial, lib)  # atomic: concurrent processes never load a half-written file
    loaded = {f.name(): ca.external(f.name(), str(lib)) for f in functions}
    return CompiledLibrary(loaded, lib, native=True, cached=cached, key=key, source=src,
                           compile_seconds=0.0 if cached else time.perf_counter() - t0)
