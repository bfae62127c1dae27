"""Compile CasADi Functions to native code with the system C compiler, cached on disk.

:func:`compiled` generates C for a set of Functions (CasADi's code
generator), hashes the source together with the compiler command and the
CasADi version, builds a shared library into the cache directory unless one
with that hash exists, and loads it back with ``casadi.external``.  A second
run therefore does not recompile.  Without a C compiler, the Functions are
returned as they are (CasADi's virtual machine) and a
:class:`~dsclab.design.errors.CompilerWarning` is issued once.

The cache directory is ``$DSCLAB_CACHE_DIR``, else ``$XDG_CACHE_HOME/dsclab``,
else ``$HOME/.cache/dsclab``.  When it cannot be created or written (or HOME is
unset), a temporary directory of this process is used instead (removed at exit)
and a :class:`CacheWarning` is issued once; when not even that can be written,
the Functions run on CasADi's virtual machine, with one :class:`CacheWarning`.

Cache entries verify themselves.  An entry is ``<tag>-<key>-<sha256>.so``: the
SHA-256 of the library's own bytes is part of its name, and the file is hashed
and compared *before* it is loaded, since loading a damaged (say truncated)
shared library can kill the process with a bus error.  A damaged entry, or one
from before this scheme (``<tag>-<key>.so``, no checksum), is removed and
rebuilt (:attr:`CompiledLibrary.repaired`, logged on ``dsclab.design.compile``).
Temporary files of compiles that were killed (``<tag>-<key>.<pid>.c``,
``.<pid>.so.tmp``) are removed when their process is gone and they are older
than :data:`STALE_SECONDS` (or older than :data:`ABANDONED_SECONDS` whatever the
process), so concurrent cold-cache runs never lose a file another live process
is writing.

Examples
--------
>>> import casadi as ca
>>> x = ca.SX.sym('x')
>>> lib = compiled([ca.Function('sq', [x], [x * x])], tag='doctest')
>>> float(lib['sq'](3.0))
9.0
>>> lib.path.name.startswith('doctest-') and len(lib.path.stem.split('-')[-1])
64
"""

from __future__ import annotations

import atexit
import hashlib
import logging
import os
import re
import shutil
import subprocess
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import casadi as ca

from .errors import CompilerWarning, DsclabWarning

__all__ = ["CompiledLibrary", "compiled", "cache_dir", "find_compiler", "remove_stale_temporaries",
           "process_alive",
           "CFLAGS", "CacheWarning",
           "STALE_SECONDS", "ABANDONED_SECONDS"]

#: Flags for the shared library of a simulation (no fast-math: results stay IEEE-exact).
CFLAGS = ("-O3", "-fPIC", "-shared")
#: A temporary file of a compile whose process is gone is removed once older than this (s).
STALE_SECONDS = 120.0
#: A temporary file older than this (s) is removed whatever its process (PIDs can be reused).
ABANDONED_SECONDS = 3600.0
_warned = False
_log = logging.getLogger(__name__)
_TEMP = re.compile(r"^.+-[0-9a-f]{20}\.(?P<pid>\d+)\.(?:c|so\.tmp)$")


class CacheWarning(DsclabWarning):
    """The compile cache directory cannot be used: a temporary one (or CasADi's VM) is used."""


@dataclass
class _CacheState:
    """What this process found out about cache directories (each looked at once)."""

    checked: dict = field(default_factory=dict)      # configured path -> usable Path or None
    fallback: Path | None = None
    fallback_failed: bool = False
    warned: bool = False


_state = _CacheState()


def _configured() -> tuple[Path | None, str]:
    """The configured cache directory and where it came from; None when HOME is needed and unset."""
    env = os.environ.get("DSCLAB_CACHE_DIR")
    if env:
        return Path(env), "DSCLAB_CACHE_DIR"
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg:
        return Path(xdg) / "dsclab", "XDG_CACHE_HOME"
    home = os.environ.get("HOME")
    if not home:
        return None, "HOME"
    return Path(home) / ".cache" / "dsclab", "HOME"


def _usable(path: Path) -> str | None:
    """None when ``path`` is (now) a writable directory, else why not (one phrase)."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=".write-test-", dir=path)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        return (exc.strerror or type(exc).__name__).lower()
    return None


def _remove_fallback(path: Path, pid: int) -> None:
    if os.getpid() == pid:   # not in a forked child: the parent still uses it
        shutil.rmtree(path, ignore_errors=True)


def _warn_once(message: str) -> None:
    if not _state.warned:
        _state.warned = True
        warnings.warn(message, CacheWarning, stacklevel=4)


def cache_dir() -> Path | None:
    """Where compiled libraries are kept (created on demand), or None when nothing can be written.

    ``$DSCLAB_CACHE_DIR``, else ``$XDG_CACHE_HOME/dsclab``, else ``$HOME/.cache/dsclab``;
    when that cannot be created or written, or HOME is unset, a temporary
    directory of this process (removed at exit, and set as ``DSCLAB_CACHE_DIR`` for
    the processes it starts), with one :class:`CacheWarning`.

    Examples
    --------
    >>> cache_dir().is_dir()
    True
    """
    base, source = _configured()
    key = str(base)
    if key in _state.checked:
        return _state.checked[key]
    if base is None:
        why = "HOME is not set (nor DSCLAB_CACHE_DIR, XDG_CACHE_HOME)"
    else:
        problem = _usable(base)
        why = (None if problem is None
               else f"the compile cache {base} ({source}) cannot be used: {problem}")
    if why is None:
        _state.checked[key] = base
        return base
    if _state.fallback is None and not _state.fallback_failed:
        try:
            _state.fallback = Path(tempfile.mkdtemp(prefix="dsclab-cache-"))
            atexit.register(_remove_fallback, _state.fallback, os.getpid())
            # worker processes (spawned by sweeps) inherit it: they share this process's
            # temporary cache instead of each warning and compiling into its own
            os.environ["DSCLAB_CACHE_DIR"] = str(_state.fallback)
        except OSError as exc:
            _state.fallback_failed = True
            why += f", and no temporary directory can be made ({(exc.strerror or '').lower()})"
    if _state.fallback is not None:
        _warn_once(f"{why}: compiled code is cached in a temporary directory for this run only "
                   "(set DSCLAB_CACHE_DIR to a writable directory)")
    else:
        _warn_once(f"{why}: running CasADi's virtual machine, which is much slower "
                   "(set DSCLAB_CACHE_DIR to a writable directory)")
    _state.checked[key] = _state.fallback
    return _state.fallback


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


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` runs on this machine (a zombie, killed but not yet reaped, does not).

    Examples
    --------
    >>> process_alive(os.getpid())
    True
    """
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, OSError):  # another user's process: it exists
        return True
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):  # no /proc: trust kill(pid, 0)
        return True


def remove_stale_temporaries(cache: Path, *, now: float | None = None) -> list[Path]:
    """Remove the temporary files of killed compiles from ``cache``; returns what was removed.

    A file ``<tag>-<key>.<pid>.c`` or ``.<pid>.so.tmp`` is stale when process
    ``pid`` is gone and the file is older than :data:`STALE_SECONDS`, or when it
    is older than :data:`ABANDONED_SECONDS`.  A live process's file is kept.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     mine = Path(d, f"t-{'0' * 20}.{os.getpid()}.c")
    ...     _ = mine.write_text('')
    ...     old = time.time() - 2 * ABANDONED_SECONDS
    ...     os.utime(mine, (old, old))
    ...     [p.name == mine.name for p in remove_stale_temporaries(Path(d))]
    [True]
    """
    now = time.time() if now is None else now
    removed = []
    try:
        entries = list(os.scandir(cache))
    except OSError:
        return removed
    for entry in entries:
        m = _TEMP.match(entry.name)
        if m is None:
            continue
        try:
            age = now - entry.stat(follow_symlinks=False).st_mtime
        except OSError:
            continue
        if age > ABANDONED_SECONDS or (age > STALE_SECONDS and not process_alive(int(m["pid"]))):
            try:
                os.unlink(entry.path)
            except OSError:
                continue
            removed.append(Path(entry.path))
    return removed


def _valid_entry(cache: Path, stem: str) -> tuple[Path | None, int]:
    """A verified library ``<stem>-<sha256>.so`` in ``cache`` and how many damaged or
    checksum-less entries of ``stem`` were removed."""
    removed = 0
    legacy = cache / f"{stem}.so"            # before checksums: cannot be verified
    if legacy.exists():
        legacy.unlink(missing_ok=True)
        removed += 1
    candidates = sorted(cache.glob(f"{stem}-*.so"), key=lambda p: p.name)
    for lib in candidates:
        digest = lib.stem[len(stem) + 1:]
        if not re.fullmatch(r"[0-9a-f]{64}", digest):
            continue
        try:
            ok = _sha256_file(lib) == digest
        except OSError:
            ok = False
        if ok:
            return lib, removed
        _log.warning("compile cache: %s is damaged (checksum mismatch); rebuilding it", lib)
        lib.unlink(missing_ok=True)
        removed += 1
    return None, removed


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
    repaired : int
        Damaged or checksum-less cache entries of this library removed (and rebuilt).
    """

    functions: dict
    path: Path | None
    native: bool
    compile_seconds: float = 0.0
    cached: bool = False
    key: str = ""
    source: Path | None = field(default=None, repr=False)
    repaired: int = 0

    def __getitem__(self, name: str) -> ca.Function:
        return self.functions[name]


def _vm(functions: Sequence[ca.Function]) -> CompiledLibrary:
    return CompiledLibrary({f.name(): f for f in functions}, None, native=False)


def compiled(functions: Sequence[ca.Function], *, tag: str, cflags: Sequence[str] = CFLAGS,
             force_vm: bool = False, extra_source: str = "",
             externals: Sequence[str] = ()) -> CompiledLibrary:
    """Compile ``functions`` into one cached shared library and load them back.

    Parameters
    ----------
    functions
        CasADi Functions with distinct names.
    tag
        Short name used in the file names (``<tag>-<key>-<sha256>.so``).
    cflags
        Compiler flags.
    force_vm
        Skip compilation and use CasADi's virtual machine.
    extra_source
        Hand-written C appended to the generated source (it may call the
        generated functions by name); part of the cache key.
    externals
        Names of CasADi external functions defined in ``extra_source``, loaded
        too.  In VM mode (no compiler, ``force_vm``) they are absent from the
        result: check :attr:`CompiledLibrary.native`.

    Returns
    -------
    CompiledLibrary
        Loaded from a cache entry only after its checksum matched.
    """
    global _warned
    t0 = time.perf_counter()
    cc = None if force_vm else find_compiler()
    if cc is None:
        if not force_vm and not _warned:
            warnings.warn("no C compiler found (set CC or install gcc): running CasADi's virtual "
                          "machine, which is much slower", CompilerWarning, stacklevel=2)
            _warned = True
        return _vm(functions)
    cache = cache_dir()
    if cache is None:
        return _vm(functions)

    with tempfile.TemporaryDirectory() as tmp:
        cname = f"{tag}.c"
        gen = ca.CodeGenerator(cname, {"with_header": False, "verbose": False})
        for f in functions:
            gen.add(f)
        gen.generate(tmp + os.sep)
        source = Path(tmp, cname).read_text()
    if extra_source:
        source += "\n" + extra_source
    h = hashlib.sha256()
    for part in (source, cc, " ".join(cflags), ca.__version__):
        h.update(part.encode())
        h.update(b"\0")
    key = h.hexdigest()[:20]
    stem = f"{tag}-{key}"
    src = cache / f"{stem}.c"
    lib, repaired = _valid_entry(cache, stem)
    cached = lib is not None
    if not cached:
        remove_stale_temporaries(cache)
        # per-process output, renamed into place under the name of its own checksum:
        # concurrent processes never read or load a half-written file.  The source goes
        # in on stdin, so no per-process file name reaches the library and every build
        # of one source is byte-identical (concurrent builds write the same entry).
        partial = cache / f"{stem}.{os.getpid()}.so.tmp"
        own_src = cache / f"{stem}.{os.getpid()}.c"
        try:
            cache.mkdir(parents=True, exist_ok=True)   # removed since cache_dir() looked?
            cmd = [cc, *cflags, "-x", "c", "-", "-x", "none", "-o", str(partial), "-lm"]
            proc = subprocess.run(cmd, input=source, capture_output=True, text=True, check=False)
            if proc.returncode != 0:
                raise RuntimeError(f"C compilation failed ({' '.join(cmd)}):\n"
                                   f"{proc.stderr[-2000:]}")
            lib = cache / f"{stem}-{_sha256_file(partial)}.so"
            own_src.write_text(source)                  # kept beside it, for reading
            os.replace(own_src, src)
            os.replace(partial, lib)  # atomic: concurrent processes never load a half-written file
        finally:
            own_src.unlink(missing_ok=True)
            partial.unlink(missing_ok=True)
    loaded = {name: ca.external(name, str(lib))
              for name in [*(f.name() for f in functions), *externals]}
    return CompiledLibrary(loaded, lib, native=True, cached=cached, key=key, source=src,
                           compile_seconds=0.0 if cached else time.perf_counter() - t0,
                           repaired=repaired)
