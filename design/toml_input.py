"""Reading TOML input files safely, and the field checks every loader shares.

:func:`read_toml` parses a scenario or ranges file with a size cap, a depth cap
and one-line errors; :func:`check_table`, :func:`check_vector` and
:func:`check_choice` validate the parsed tables field by field.  Every fault is
a :class:`~dsclab.design.errors.ScenarioError` naming the file or the field.

Examples
--------
>>> check_vector("initial.x2f", [1, 2.5], 2)
(1.0, 2.5)
>>> check_choice("simulation.integrator", "rk5", ("rk4", "euler"))
Traceback (most recent call last):
...
dsclab.design.errors.ScenarioError: simulation.integrator: expected one of 'rk4', 'euler', got 'rk5'
"""

from __future__ import annotations

import os
import stat
import tomllib
from pathlib import Path
from typing import Any, Mapping

from .errors import ScenarioError
from .params import check_number

__all__ = ["read_toml", "check_table", "check_vector", "check_choice", "MAX_FILE_BYTES",
           "MAX_DEPTH"]

#: Largest scenario or ranges file :func:`read_toml` reads (bytes): 1 MiB.
MAX_FILE_BYTES = 2**20
#: Deepest nesting of tables and arrays :func:`read_toml` accepts (a scenario needs 4).
MAX_DEPTH = 16


def check_table(section: str, data: Any, allowed: Mapping[str, bool]) -> Mapping[str, Any]:
    """Refuse non-tables, unknown keys and missing required keys (allowed: name → required).

    ``section`` is the dotted path of the table ("" for the top level of the file).

    Examples
    --------
    >>> check_table("initial", {"robot": [0, 0, 0], "speed": 1}, {"robot": True})
    Traceback (most recent call last):
    ...
    dsclab.design.errors.ScenarioError: initial.speed: expected one of robot (unknown field)
    """
    if not isinstance(data, Mapping):
        raise ScenarioError(section or "scenario", "a table", type(data).__name__)
    prefix = f"{section}." if section else ""
    for key in data:
        if key not in allowed:
            raise ScenarioError(f"{prefix}{key}", f"one of {', '.join(allowed)}",
                                detail="unknown field")
    for key, required in allowed.items():
        if required and key not in data:
            raise ScenarioError(f"{prefix}{key}", "a value", detail="missing")
    return data


def check_vector(fieldname: str, value: Any, n: int) -> tuple[float, ...]:
    """``value`` as a tuple of ``n`` finite floats, else a ScenarioError naming ``fieldname``.

    Examples
    --------
    >>> check_vector("initial.x2f", [0.5], 2)
    Traceback (most recent call last):
    ...
    dsclab.design.errors.ScenarioError: initial.x2f: expected an array of 2 numbers, got [0.5]
    """
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ScenarioError(fieldname, f"an array of {n} numbers", value)
    return tuple(check_number(f"{fieldname}[{i}]", v) for i, v in enumerate(value))


def check_choice(fieldname: str, value: Any, choices: tuple[str, ...]) -> str:
    """``value`` when it is one of ``choices``, else a ScenarioError naming ``fieldname``."""
    if value not in choices:
        raise ScenarioError(fieldname, f"one of {', '.join(repr(c) for c in choices)}", value)
    return value


def read_toml(path: str | Path, *, what: str) -> dict:
    """Parse a TOML file; any fault is a one-line :class:`ScenarioError` naming the file.

    The file is opened in binary and at most :data:`MAX_FILE_BYTES` + 1 bytes are
    read, so a huge file, ``/dev/zero`` or a never-ending pipe is refused at once.
    Refused, each in one line naming ``path``: a missing or unreadable file, a
    directory, more than :data:`MAX_FILE_BYTES` bytes, a NUL byte (a binary
    file), text that is not UTF-8, invalid TOML, an integer literal too long to
    convert, and arrays or inline tables nested deeper than :data:`MAX_DEPTH`
    (the dotted path of the first too-deep value is named).

    Examples
    --------
    >>> read_toml("no-such.toml", what="a readable file")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    dsclab.design.errors.ScenarioError: no-such.toml: expected a readable file (...)
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "bin.toml"
    >>> _ = f.write_bytes(b"name = 'x'" + bytes(1))
    >>> read_toml(f, what="a scenario file")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    dsclab.design.errors.ScenarioError: ...bin.toml: expected a text file (a NUL byte at offset 10: is it binary?)
    """
    path = Path(path)
    where = str(path)
    data = _read_capped(path, what)
    nul = data.find(b"\x00")
    if nul >= 0:
        raise ScenarioError(where, "a text file", detail=f"a NUL byte at offset {nul}: is it binary?")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise ScenarioError(where, "UTF-8 text", detail=f"byte 0x{data[exc.start]:02x} on line "
                                                        f"{line} is not UTF-8") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(where, "valid TOML", detail=str(exc)) from None
    except RecursionError:
        raise ScenarioError(where, f"arrays and tables nested at most {MAX_DEPTH} deep",
                            detail="nested too deep to parse") from None
    except ValueError as exc:   # e.g. an integer literal of more than 4300 digits
        raise ScenarioError(where, "valid TOML", detail=" ".join(str(exc).split())[:200]) from None
    _check_depth(where, doc)
    return doc


def _read_capped(path: Path, what: str) -> bytes:
    """At most MAX_FILE_BYTES bytes of ``path``, else a one-line ScenarioError."""
    where = str(path)
    try:
        # O_NONBLOCK: opening a FIFO without a writer must not hang
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except IsADirectoryError:
        raise ScenarioError(where, what, detail="is a directory") from None
    except OSError as exc:
        raise ScenarioError(where, what, detail=exc.strerror or str(exc)) from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise ScenarioError(where, what, detail="is a directory")
        if stat.S_ISREG(st.st_mode) and st.st_size > MAX_FILE_BYTES:
            raise ScenarioError(where, f"a file of at most {MAX_FILE_BYTES} bytes",
                                detail=f"it has {st.st_size} bytes")
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        with os.fdopen(fd, "rb", closefd=True) as fh:
            fd = -1
            data = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ScenarioError(where, what, detail=exc.strerror or str(exc)) from None
    finally:
        if fd >= 0:
            os.close(fd)
    if len(data) > MAX_FILE_BYTES:
        raise ScenarioError(where, f"a file of at most {MAX_FILE_BYTES} bytes",
                            detail="it is larger (or endless)")
    return data


def _check_depth(where: str, doc: Mapping[str, Any]) -> None:
    """Refuse values nested deeper than MAX_DEPTH (an explicit stack: no recursion)."""
    stack: list[tuple[str, Any, int]] = [("", doc, 0)]
    while stack:
        name, value, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise ScenarioError(f"{where}: {name}", f"arrays and tables nested at most "
                                                    f"{MAX_DEPTH} deep")
        if isinstance(value, Mapping):
            stack += [(f"{name}.{k}" if name else str(k), v, depth + 1) for k, v in value.items()]
        elif isinstance(value, list):
            stack += [(f"{name}[{i}]", v, depth + 1) for i, v in enumerate(value)]
