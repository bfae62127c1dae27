"""``kind = "csv"`` references: a recorded path (t, x, y) read safely and smoothed.

The file is read in binary with a size cap (:data:`MAX_CSV_BYTES`, checked
before the whole file is read) and a row cap (:data:`MAX_CSV_ROWS`); its
header row must name the columns ``t``, ``x`` and ``y`` (others are ignored);
every value is parsed with ``float`` (never evaluated) and must be finite; t
must increase strictly.  Time is shifted so the path starts at t = 0.  The
samples are smoothed by :func:`dsclab.design.splines.least_squares` with knots
``knot_spacing`` seconds apart (default :data:`DEFAULT_KNOT_SPACING`).  The
reference keeps the samples inline, so saving the scenario does not depend on
the file.

Examples
--------
>>> import numpy as np
>>> t = list(np.linspace(0, 20, 81))
>>> ref = csv_reference({"t": t, "x": [0.4 * v for v in t], "y": [0.0] * 81}, {})
>>> ref.end, round(ref.evaluate(10.0)[0], 9)
(20.0, 0.4)
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any, Mapping

from .errors import ScenarioError
from .params import check_number

__all__ = ["csv_reference", "read_path_csv", "MAX_CSV_BYTES", "MAX_CSV_ROWS",
           "DEFAULT_KNOT_SPACING"]

#: Largest path file read (bytes): 4 MiB.
MAX_CSV_BYTES = 4 * 2**20
#: Most samples of a recorded path (file rows or inline values).
MAX_CSV_ROWS = 100_000
#: Default knot spacing of the smoothing spline (s).
DEFAULT_KNOT_SPACING = 2.0


def read_path_csv(path: str | Path) -> tuple[list[float], list[float], list[float]]:
    """Columns t, x, y of a CSV file with a header row; one-line errors naming ``reference.file``.

    Examples
    --------
    >>> read_path_csv("no-such.csv")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    dsclab.design.errors.ScenarioError: reference.file: expected a readable CSV file (...)
    """
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_CSV_BYTES + 1)
    except OSError as exc:
        raise ScenarioError("reference.file", "a readable CSV file",
                            detail=f"{path.name}: {exc.strerror or type(exc).__name__}") from None
    if len(data) > MAX_CSV_BYTES:
        raise ScenarioError("reference.file", f"a CSV file of at most {MAX_CSV_BYTES} bytes",
                            detail=f"{path.name} is larger")
    if b"\x00" in data:
        raise ScenarioError("reference.file", "a text CSV file", detail=f"{path.name} has a "
                            "NUL byte")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ScenarioError("reference.file", "UTF-8 text", detail=path.name) from None
    rows = csv.reader(io.StringIO(text))
    header = next(rows, None)
    if header is None:
        raise ScenarioError("reference.file", "a CSV file with a header row t, x, y",
                            detail=f"{path.name} is empty")
    names = [h.strip() for h in header]
    missing = [c for c in ("t", "x", "y") if c not in names]
    if missing:
        raise ScenarioError("reference.file", "a header row naming the columns t, x, y",
                            detail=f"{path.name} lacks {', '.join(missing)}")
    cols = [names.index(c) for c in ("t", "x", "y")]
    out: tuple[list[float], ...] = ([], [], [])
    for line, row in enumerate(rows, start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(out[0]) >= MAX_CSV_ROWS:
            raise ScenarioError("reference.file", f"at most {MAX_CSV_ROWS} rows",
                                detail=f"{path.name} has more")
        for j, c in enumerate(cols):
            try:
                value = float(row[c])
            except (IndexError, ValueError):
                raise ScenarioError("reference.file", f"a number in column {'txy'[j]}",
                                    detail=f"{path.name} line {line}") from None
            if not math.isfinite(value):
                raise ScenarioError("reference.file", f"a finite number in column {'txy'[j]}",
                                    detail=f"{path.name} line {line}")
            out[j].append(value)
    return out


def _samples(data: Mapping[str, Any], base_dir) -> tuple[list[float], ...]:
    inline = [k for k in ("t", "x", "y") if k in data]
    if "file" in data:
        if inline:
            raise ScenarioError(f"reference.{inline[0]}", "no inline samples with reference.file")
        name = data["file"]
        if not isinstance(name, str) or not name:
            raise ScenarioError("reference.file", "a file name", name)
        path = Path(name)
        if not path.is_absolute() and base_dir is not None:
            path = Path(base_dir) / path
        return read_path_csv(path)
    if len(inline) != 3:
        raise ScenarioError("reference.file", "a CSV file, or inline arrays t, x and y",
                            detail="missing")
    out = []
    for k in ("t", "x", "y"):
        v = data[k]
        if not isinstance(v, (list, tuple)):
            raise ScenarioError(f"reference.{k}", "an array of numbers", type(v).__name__)
        if len(v) > MAX_CSV_ROWS:
            raise ScenarioError(f"reference.{k}", f"at most {MAX_CSV_ROWS} values",
                                detail=f"{len(v)} given")
        out.append([check_number(f"reference.{k}[{i}]", x) for i, x in enumerate(v)])
    if not len(out[0]) == len(out[1]) == len(out[2]):
        raise ScenarioError("reference.x", f"as many values as reference.t ({len(out[0])})",
                            detail=f"x has {len(out[1])}, y has {len(out[2])}")
    return tuple(out)


def csv_reference(data: Mapping[str, Any], common: Mapping[str, Any], *, base_dir=None):
    """The :class:`~dsclab.design.paths.SplinePath` of a ``kind = "csv"`` table.

    ``common`` holds the shared keyword fields (``omega_max``).
    """
    from .paths import SplinePath
    from .splines import least_squares
    t, x, y = _samples(data, base_dir)
    if len(t) < 2:
        raise ScenarioError("reference.t", "at least 2 samples", detail=f"{len(t)} given")
    for i in range(1, len(t)):
        if t[i] <= t[i - 1]:
            raise ScenarioError(f"reference.t[{i}]", f"a time greater than t[{i - 1}] = "
                                f"{t[i - 1]:g} (t must increase)", t[i])
    t0 = t[0]
    t = [v - t0 for v in t]
    spacing = check_number("reference.knot_spacing",
                           data.get("knot_spacing", DEFAULT_KNOT_SPACING), positive=True)
    path = least_squares(t, x, y, knot_spacing=spacing)
    source = {"t": tuple(t), "x": tuple(x), "y": tuple(y), "knot_spacing": spacing}
    return SplinePath(kind="csv", source=tuple(source.items()), path=path, end_time=float(t[-1]),
                      hold_last=data.get("hold_last", False), **dict(common))
