"""Results of the symbolic work (derivation checks, Remark 3 sizes) kept between runs.

What ``dsclab check`` and the SymPy half of Remark 3 compute depends only on the
source of the symbolic layer, the expected-results file and the library versions.
:func:`source_fingerprint` hashes exactly that; :func:`read_cached` and
:func:`write_cached` keep one JSON file per fingerprint in the dsclab cache
directory (:func:`~dsclab.design.compile.cache_dir`: ``$DSCLAB_CACHE_DIR``, else
``$XDG_CACHE_HOME/dsclab``, else ``~/.cache/dsclab``), under ``results/``.

A cache file is user input: it is read as JSON only (nothing in it is evaluated),
its envelope must name the format, the version, the kind and the very key it is
stored under, and the caller validates the payload.  Anything else -- a file that
does not parse, one written for another key, a payload the caller rejects -- is
ignored with one :class:`~dsclab.design.compile.CacheWarning` and the result is
computed again (and the file rewritten).  Files are written atomically (a
temporary file renamed into place), so processes running at the same time never
see half a file.

File format (``results/<kind>-<key>.json``)::

    {"format": "dsclab-result-cache", "version": 1, "kind": "checks",
     "key": "<64 hex digits>", "inputs": {...what was hashed, for a reader...},
     "payload": {...}}

Examples
--------
>>> key = source_fingerprint()
>>> len(key), source_fingerprint() == key
(64, True)
>>> source_fingerprint(extra=[b'another expected file']) != key
True
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import warnings
from importlib import metadata
from pathlib import Path
from typing import Any, Callable, Iterable

from ...design.compile import CacheWarning, cache_dir

__all__ = ["CACHE_FORMAT", "CACHE_VERSION", "FINGERPRINT_PACKAGES", "source_fingerprint",
           "source_files", "cache_path", "read_cached", "write_cached", "CacheRejected"]

#: The ``format`` field of every result cache file.
CACHE_FORMAT = "dsclab-result-cache"
#: Bumped when the layout of a payload changes: older files are then ignored.
CACHE_VERSION = 1
#: The dsclab packages whose files are hashed: the symbolic layer and the design layer
#: (some checks live in ``dsclab.design``: assumptions, agreement, units, the scenarios).
FINGERPRINT_PACKAGES = ("symbolic", "design")
#: Library versions that are hashed too (a new SymPy may simplify differently).
_VERSIONED = ("sympy", "casadi", "numpy")
_ROOT = Path(__file__).resolve().parents[2]


class CacheRejected(ValueError):
    """A cache payload failed validation (raised by a caller's ``validate``)."""


def source_files(packages: Iterable[str] = FINGERPRINT_PACKAGES) -> list[Path]:
    """Every file of the named dsclab packages (sources, TOML, C templates), sorted.

    Examples
    --------
    >>> names = {p.name for p in source_files()}
    >>> {'controller.py', 'expected.toml', 'checking.py'} <= names
    True
    """
    files = []
    for pkg in packages:
        base = _ROOT / pkg
        for p in base.rglob("*"):
            if p.is_file() and "__pycache__" not in p.parts and not p.name.endswith(".pyc"):
                files.append(p)
    return sorted(files)


def source_fingerprint(*, extra: Iterable[bytes] = (),
                       packages: Iterable[str] = FINGERPRINT_PACKAGES) -> str:
    """SHA-256 (hex) of the files of ``packages``, the versions of SymPy, CasADi and
    NumPy, and ``extra`` (e.g. the text of a non-default expected file).

    Examples
    --------
    >>> source_fingerprint(packages=()) == source_fingerprint(packages=())
    True
    """
    h = hashlib.sha256(f"{CACHE_FORMAT} {CACHE_VERSION}\n".encode())
    for p in source_files(packages):
        h.update(p.relative_to(_ROOT).as_posix().encode() + b"\0")
        h.update(hashlib.sha256(p.read_bytes()).digest())
    for lib in _VERSIONED:
        try:
            h.update(f"{lib}=={metadata.version(lib)}\n".encode())
        except metadata.PackageNotFoundError:
            h.update(f"{lib} missing\n".encode())
    for blob in extra:
        h.update(b"extra\0" + hashlib.sha256(blob).digest())
    return h.hexdigest()


def cache_path(kind: str, key: str) -> Path | None:
    """The file of ``kind``'s results under ``key``, or None without a usable cache directory."""
    base = cache_dir()
    return None if base is None else base / "results" / f"{kind}-{key}.json"


def _warn(path: Path, why: str) -> None:
    warnings.warn(f"ignoring the cached results {path.name}: {why}; computing them again",
                  CacheWarning, stacklevel=3)


def read_cached(kind: str, key: str, *, validate: Callable[[Any], Any]) -> Any | None:
    """The payload cached for ``kind`` and ``key``, passed through ``validate``; None when absent.

    ``validate`` receives the payload (plain JSON data) and returns the value to
    use, raising :class:`CacheRejected` (or ``KeyError``, ``TypeError``,
    ``ValueError``) for data it cannot trust; such a file, and one that does not
    parse or whose envelope is not exactly this kind and key, is ignored with a
    :class:`~dsclab.design.compile.CacheWarning`.

    Examples
    --------
    >>> import os, tempfile, warnings
    >>> with tempfile.TemporaryDirectory() as d:
    ...     os.environ['DSCLAB_CACHE_DIR'], old = d, os.environ.get('DSCLAB_CACHE_DIR')
    ...     try:
    ...         p = write_cached('demo', 'k1', {'answer': 42})
    ...         a = read_cached('demo', 'k1', validate=lambda d: d['answer'])
    ...         _ = p.write_text('{"format": "dsclab-result-cache"')
    ...         with warnings.catch_warnings(record=True) as w:
    ...             warnings.simplefilter('always')
    ...             b = read_cached('demo', 'k1', validate=lambda d: d['answer'])
    ...     finally:
    ...         _ = (os.environ.pop('DSCLAB_CACHE_DIR') if old is None
    ...              else os.environ.update(DSCLAB_CACHE_DIR=old))
    >>> a, b, 'ignoring the cached results' in str(w[0].message)
    (42, None, True)
    """
    path = cache_path(kind, key)
    if path is None or not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        _warn(path, f"it does not read as JSON ({type(exc).__name__})")
        return None
    if not isinstance(data, dict):
        _warn(path, "it is not a JSON object")
        return None
    envelope = {"format": CACHE_FORMAT, "version": CACHE_VERSION, "kind": kind, "key": key}
    for field, want in envelope.items():
        if data.get(field) != want:
            _warn(path, f"its {field!r} is {data.get(field)!r}, expected {want!r}")
            return None
    try:
        return validate(data.get("payload"))
    except (CacheRejected, KeyError, TypeError, ValueError, AttributeError) as exc:
        _warn(path, f"its payload is not valid ({type(exc).__name__}: {exc})")
        return None


def write_cached(kind: str, key: str, payload: Any, *, inputs: dict | None = None) -> Path | None:
    """Store ``payload`` (JSON-ready) for ``kind`` and ``key``, atomically; returns the file.

    Nothing is written (None) when there is no usable cache directory or it
    cannot be written: a cache that cannot be kept only costs time.
    """
    path = cache_path(kind, key)
    if path is None:
        return None
    data = {"format": CACHE_FORMAT, "version": CACHE_VERSION, "kind": kind, "key": key,
            "inputs": inputs or {}, "payload": payload}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{kind}-", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                json.dump(data, fh, ensure_ascii=False)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError:
        return None
    return path
