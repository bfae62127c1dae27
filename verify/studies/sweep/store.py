"""The files of a sweep: results.csv and meta.json, written atomically, resumed, locked.

Output directory::

    DIR/meta.json      the sweep's definition (scenario, parameters, values, seeds,
                       metric options), its SHA-256, versions, command line, status
    DIR/results.csv    one row per run: index, varied, the parameters, seed, metrics
    DIR/plots/*.png    one-at-a-time: metric vs parameter; 2-D grid: heatmaps

Runs have a stable index (point × seeds + seed number).  Finished blocks are
appended to ``results.csv`` as complete lines, flushed and fsync'ed; a line cut
short by a kill is dropped when the sweep is resumed (``resume=True``), which
keeps every complete row and evaluates only the missing indices.  When the
sweep is complete the file is rewritten in index order.  ``meta.json`` refuses
a resume with a different definition, and ``DIR/.lock`` a second process
writing to the same directory.

Examples
--------
>>> import tempfile
>>> spec = SweepSpec.parse("k1=1,2")
>>> run = SweepRun(0, "k1", {"k1": 1.0}, seed=0)
>>> with tempfile.TemporaryDirectory() as d:
...     path = Path(d) / "results.csv"
...     lines = _csv_lines([_columns(spec), _row_text(run, [0.0] * len(METRICS))])
...     _atomic_write(path, lines + "1,k1,2.0,0,0.1")     # a line cut short by a kill
...     kept = read_results(path)
>>> [(r['index'], r['varied'], r['k1'], r['seed'], r['diverged']) for r in kept]
[(0, 'k1', 1.0, 0, 0.0)]
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import json
import os
import platform
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ....design.outdir import prepare_output_dir
from ....design.scenario import Scenario
from ...sim.metrics import METRICS, MetricOptions, constant_metrics, with_unit
from .spec import KEY_METRICS, SweepError, SweepRun, SweepSpec

__all__ = ["FORMAT", "SweepResult", "read_results"]

#: Version of the layout of meta.json / results.csv.
FORMAT = 1


# --------------------------------------------------------------------------------------
# results.csv and meta.json
# --------------------------------------------------------------------------------------

def _columns(spec: SweepSpec, extra: Sequence[str] = ()) -> list[str]:
    """The header of results.csv: ``extra`` are the limit metrics (``sat_u``, ``sat_ia``) of a
    scenario with actuator limits, after :data:`METRICS` (none without limits)."""
    return ["index", "varied", *spec.names, "seed", *METRICS, *extra]


def _fmt(v) -> str:
    return repr(float(v))


def _row_text(run: SweepRun, metrics: Sequence[float]) -> list[str]:
    return [str(run.index), run.varied, *(_fmt(v) for v in run.params.values()), str(run.seed),
            *(_fmt(v) for v in metrics)]


def _csv_lines(rows: Sequence[Sequence[str]]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(rows)
    return buf.getvalue()


def _same(a: float, b: float) -> bool:
    return a == b or (a != a and b != b)


def _parse_row(fields: list[str], n_params: int) -> tuple[int, str, tuple, int, list[float]]:
    index = int(fields[0])
    params = tuple(float(v) for v in fields[2:2 + n_params])
    seed = int(fields[2 + n_params])
    metrics = [float(v) for v in fields[3 + n_params:]]
    return index, fields[1], params, seed, metrics


def read_results(path: str | Path) -> list[dict[str, Any]]:
    """The complete rows of a ``results.csv`` as dicts (``index``, ``seed`` int; ``varied`` str;
    the rest float), in file order; a line cut short at the end is left out."""
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    if "\n" not in text:
        return []
    text = text[:text.rindex("\n") + 1]
    reader = csv.reader(io.StringIO(text))
    header = next(reader)
    rows = []
    for fields in reader:
        if len(fields) != len(header):
            continue
        row: dict[str, Any] = {}
        for name, v in zip(header, fields):
            row[name] = v if name == "varied" else (int(v) if name in ("index", "seed")
                                                    else float(v))
        rows.append(row)
    return rows


def _has_rows(results: Path) -> bool:
    """Whether ``results`` has anything after its header line."""
    if not results.exists():
        return False
    with open(results, "rb") as fh:
        fh.readline()
        return bool(fh.read(1))


def _fsync_write(fh, text: str) -> None:
    fh.write(text)
    fh.flush()
    os.fsync(fh.fileno())


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", encoding="utf-8", newline="") as fh:
        _fsync_write(fh, text)
    os.replace(tmp, path)
    try:  # make the rename durable
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:  # pragma: no cover (directories cannot be opened on some systems)
        pass


def _load_rows(results: Path, columns: list[str], runs: list[SweepRun]) -> tuple[dict, bool]:
    """Complete, valid rows of an existing results.csv: index → fields; and whether the file
    must be rewritten (a partial last line or a duplicate was dropped)."""
    raw = results.read_bytes()
    cut = raw.rfind(b"\n") + 1
    dirty = cut != len(raw)
    try:
        text = raw[:cut].decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SweepError("--resume", "a results.csv written by dsclab sweep",
                         detail=f"{results}: {exc.reason} at byte {exc.start}") from None
    lines = list(csv.reader(io.StringIO(text)))
    if not lines:
        return {}, True
    if lines[0] != columns:
        raise SweepError("--resume", "results.csv with the columns of this sweep",
                         detail=f"{results} has the columns {','.join(lines[0])[:80]}...")
    n_params = columns.index("seed") - 2
    rows: dict[int, list[str]] = {}
    for lineno, fields in enumerate(lines[1:], start=2):
        try:
            if len(fields) != len(columns):
                raise ValueError("wrong number of fields")
            index, varied, params, seed, _ = _parse_row(fields, n_params)
        except ValueError as exc:
            raise SweepError("--resume", "complete rows in results.csv",
                             detail=f"line {lineno} of {results}: {exc}") from None
        if not 0 <= index < len(runs):
            raise SweepError("--resume", f"row indices 0..{len(runs) - 1}",
                             detail=f"line {lineno} of {results} has index {index}")
        want = runs[index]
        if (varied != want.varied or seed != want.seed
                or not all(map(_same, params, want.params.values()))):
            raise SweepError("--resume", "rows of the sweep recorded in meta.json",
                             detail=f"line {lineno} of {results} does not match run {index}")
        if index in rows:
            dirty = True
            continue
        rows[index] = fields
    return rows, dirty


def _versions(dask: bool) -> dict[str, str]:
    from importlib import metadata
    names = ["dsclab", "casadi", "numpy", "matplotlib"] + (["dask", "distributed"] if dask else [])
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for n in names:
        try:
            out[n] = metadata.version(n)
        except metadata.PackageNotFoundError:
            out[n] = "not installed"
    return out


def _definition(scenario: Scenario, spec: SweepSpec, seeds: tuple[int, ...],
                options: MetricOptions, columns: list[str], n_runs: int) -> dict:
    return {"format": FORMAT, "scenario": scenario.to_dict(), **spec.to_dict(),
            "seeds": list(seeds), "metric_options": dataclasses.asdict(options),
            "columns": columns, "n_runs": n_runs}


def _sha256(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":"))
                          .encode()).hexdigest()


def _open_output(out: Path, definition: dict, digest: str, columns: list[str],
                 runs: list[SweepRun], *, resume: bool, force: bool
                 ) -> tuple[dict[int, list[str]], dict | None]:
    """Ready the directory ``out`` (locked by the caller) for the sweep ``definition``.

    Stale temporary files are removed.  With ``resume``, ``out/meta.json`` must record
    this sweep (``digest`` is the SHA-256 of ``definition``) and the complete rows of
    ``out/results.csv`` are kept (the file is rewritten when a partial last line or a
    duplicate is dropped); otherwise a results.csv with rows is refused unless
    ``force``, and results.csv, meta.json and the plots are removed.

    Returns the rows kept (index → fields) and the old meta.json (None when the sweep
    starts over).
    """
    results, meta_path, plot_dir = out / "results.csv", out / "meta.json", out / "plots"
    for stale in out.glob(".*.tmp"):
        stale.unlink(missing_ok=True)
    has_rows = _has_rows(results)
    old_meta = None
    if meta_path.exists():
        try:
            old_meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            old_meta = None
    done: dict[int, list[str]] = {}
    if has_rows and resume:
        if old_meta is None or "definition_sha256" not in old_meta:
            raise SweepError("--resume", "a readable meta.json next to results.csv",
                             detail=f"{meta_path} is missing or unreadable; use --force to "
                                    "start over")
        if old_meta["definition_sha256"] != digest:
            old = old_meta.get("definition", {})
            diff = [k for k in definition
                    if old.get(k) != json.loads(json.dumps(definition[k]))]
            old_cols = old.get("columns")
            if diff == ["columns"] and isinstance(old_cols, list):
                new = [c for c in columns if c not in old_cols]
                gone = [c for c in old_cols if c not in columns]
                raise SweepError(
                    "--resume", "a results.csv with this dsclab's metric columns",
                    str(results),
                    detail="written by a dsclab with other metrics: "
                           + "; ".join(p for p in (
                               f"it lacks {', '.join(new)}" if new else "",
                               f"{', '.join(gone)} no longer computed" if gone else "")
                               if p) + "; use --force to start over")
            raise SweepError("--resume", f"the sweep recorded in {meta_path}",
                             detail="this one differs in " + (", ".join(diff) or "its hash")
                                    + "; use --force to start over")
        done, dirty = _load_rows(results, columns, runs)
        if dirty:   # drop a partial last line (or a duplicate): rewrite the complete rows
            _atomic_write(results, _csv_lines([columns, *(done[i] for i in sorted(done))]))
    elif has_rows and not force:
        raise SweepError("--out", "a directory without results, --resume to finish the sweep "
                         "or --force to start over", detail=f"{results} exists")
    if force or not (has_rows and resume):
        for p in (results, meta_path):
            p.unlink(missing_ok=True)
        if plot_dir.is_dir():
            for p in plot_dir.glob("*.png"):
                p.unlink()
        old_meta = None
    return done, old_meta


# --------------------------------------------------------------------------------------
# what a sweep did, and one sweep per directory
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SweepResult:
    """What :func:`run_sweep` did and wrote.

    Attributes
    ----------
    out, results, meta : Path
        The output directory, ``results.csv`` and ``meta.json``.
    plots : tuple of Path
        PNGs written under ``out/plots``.
    spec : SweepSpec
    scenario : str
        The base scenario's name.
    n_runs, n_kept, n_evaluated, n_diverged : int
        Runs in the sweep; complete rows found (``resume``); runs evaluated now;
        diverged runs in the whole sweep.
    seconds : float
        Wall time of this call (validation, evaluation, plots).
    eval_seconds : float
        Wall time of the evaluation alone (worker start-up included).
    backend : str
        ``"local, N processes"``, ``"this process"`` or ``"dask ADDRESS"``.
    seeds : tuple of int
    notes : tuple of str
    """

    out: Path
    results: Path
    meta: Path
    plots: tuple[Path, ...]
    spec: SweepSpec
    scenario: str
    n_runs: int
    n_kept: int
    n_evaluated: int
    n_diverged: int
    seconds: float
    eval_seconds: float
    backend: str
    seeds: tuple[int, ...] = (0,)
    notes: tuple[str, ...] = ()

    def rows(self) -> list[dict[str, Any]]:
        """The rows of ``results.csv`` (:func:`read_results`)."""
        return read_results(self.results)

    def summary_lines(self) -> list[str]:
        """Per varied parameter: the range of the key metrics and the diverged runs."""
        rows = self.rows()
        lines = []
        groups = ([(a.name, [r for r in rows if r["varied"] == a.name]) for a in self.spec.axes]
                  if self.spec.mode == "oat" else [("grid", rows)])
        for name, sel in groups:
            if not sel:
                continue
            parts = []
            const = constant_metrics(sel, KEY_METRICS)
            for m in KEY_METRICS:
                v = np.array([r[m] for r in sel], dtype=float)
                v = v[np.isfinite(v)]
                if m in const:
                    parts.append(f"{m} constant {with_unit(f'{const[m].value:.4g}', m)}")
                elif v.size:
                    parts.append(f"{m} {with_unit(f'{v.min():.4g}..{v.max():.4g}', m)}")
            div = sum(1 for r in sel if r["diverged"])
            parts.append(f"diverged {div}/{len(sel)}")
            lines.append(f"  {name:8s} " + ", ".join(parts))
        for m, c in constant_metrics(rows, KEY_METRICS).items():
            lines.append(f"  {m} over the whole sweep: {c.note()}; greyed in the plots")
        for m, what in (("sat_u", "either wheel at its voltage limit"),
                        ("sat_ia", "a current at its limit")):
            v = np.array([r[m] for r in rows if m in r], dtype=float)
            v = v[np.isfinite(v)]
            if v.size:
                lines.append(f"  {m} (fraction of the run with {what}): {v.min():.4g}..{v.max():.4g}"
                             f" over {v.size} finite runs")
        t_peak = np.array([r.get("t_max_u", np.nan) for r in rows], dtype=float)
        t_peak = t_peak[np.isfinite(t_peak)]
        if t_peak.size:
            at0 = int(np.sum(t_peak == 0.0))
            lines.append(f"  (max_u: over the whole run, reached at t = 0 in {at0} of "
                         f"{t_peak.size} finite runs; max_u_late, max_ia_late: after T0 = "
                         f"{self._t0():g} s)")
        return lines

    def _t0(self) -> float:
        try:
            meta = json.loads(self.meta.read_text(encoding="utf-8"))
            return float(meta["definition"]["metric_options"]["t0"])
        except (OSError, ValueError, KeyError, TypeError):
            return float("nan")

    def report(self) -> str:
        """A few lines for the terminal."""
        rate = self.n_evaluated / self.eval_seconds if self.eval_seconds > 0 else float("inf")
        n_seeds = len(self.seeds)
        head = (f"dsclab sweep: {self.n_runs} runs ({self.spec.describe()}; {n_seeds} "
                f"seed{'s' if n_seeds > 1 else ''}) of scenario {self.scenario!r}: "
                f"{self.n_evaluated} evaluated in {self.eval_seconds:.1f} s ({rate:.1f} runs/s, "
                f"{self.backend})" + (f", {self.n_kept} kept from an earlier run"
                                      if self.n_kept else "")
                + f"; {self.n_diverged} diverged; {self.seconds:.1f} s in all")
        lines = [head, *[f"  note: {n}" for n in self.notes], *self.summary_lines(),
                 f"  {self.results}", f"  {self.meta}"]
        lines += [f"  {p}" for p in self.plots]
        return "\n".join(lines)


class _dir_lock:
    """An exclusive POSIX record lock on ``DIR/.lock`` while a sweep writes to ``DIR``.

    The lock belongs to this process (worker processes do not inherit it) and is
    released when the process ends, however it ends.
    """

    def __init__(self, out: Path):
        self.path = out / ".lock"
        self.fd: int | None = None

    def __enter__(self):
        prepare_output_dir(self.path.parent)   # a clear OutputError before the lock file
        try:
            import fcntl
        except ImportError:  # pragma: no cover (not POSIX: no lock)
            return self
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.lockf(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            other = os.pread(self.fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(self.fd)
            self.fd = None
            raise SweepError("--out", "a directory no other sweep is writing to",
                             str(self.path.parent), detail=f"a sweep (pid {other}) is running "
                                                          "there") from None
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, str(os.getpid()).encode(), 0)
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            os.close(self.fd)     # releases the lock
            self.fd = None
        return False
