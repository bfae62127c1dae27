"""``dsclab report``: the derivation as an executed notebook and a self-contained HTML page.

The notebook's source is the jupytext (percent-format) script
``verify/report/derivation.py``, shipped as package data: plain text in the
repository, reviewable in a diff and runnable as ``python derivation.py``.
:func:`build_report`

1. validates the scenario (:meth:`Scenario.load`, or a :class:`Scenario`
   object, written to a temporary TOML file),
2. reads the script with jupytext and injects, after the cell tagged
   ``parameters``, a cell tagged ``injected-parameters`` that sets
   ``SCENARIO = '<name or path>'`` (a ``repr``'d string literal; nothing the
   user typed is ever evaluated),
3. executes it with nbclient on a fresh kernel of *this* interpreter
   (``sys.executable -m ipykernel_launcher``, through a kernelspec in a
   temporary directory, with a temporary ``IPYTHONDIR``),
4. writes ``DIR/derivation.ipynb`` and/or ``DIR/derivation.html``
   (:func:`~dsclab.verify.report.html_page.render_html`).

Examples
--------
>>> src = report_source()
>>> '# %% tags=["parameters"]' in src and 'SCENARIO = "paper"' in src
True
>>> nb = notebook_for("paper-noise-free")
>>> [c.source for c in nb.cells if 'injected-parameters' in c.metadata.get('tags', [])]
["SCENARIO = 'paper-noise-free'"]
>>> parse_formats("html,ipynb")
('ipynb', 'html')
"""

from __future__ import annotations

import json
import os
import platform
import sys
import tempfile
import time
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Mapping, Sequence

from ...design.outdir import prepare_output_dir
from ...design.scenario import BUILTIN_SCENARIOS, Scenario

__all__ = ["SOURCE", "FORMATS", "ReportError", "ReportResult", "report_source", "notebook_for",
           "execute_notebook", "build_report", "parse_formats", "KERNEL_NAME", "TRACE_KEYS"]

#: The notebook's jupytext source, relative to this package.
SOURCE = Path(__file__).parent / "derivation.py"
#: Output formats of :func:`build_report`, in the order they are written.
FORMATS = ("ipynb", "html")
#: Name of the temporary kernelspec that runs ``sys.executable``.
KERNEL_NAME = "dsclab-python"
#: Per-cell time limit of the execution (s).
CELL_TIMEOUT = 900


class ReportError(RuntimeError):
    """The report could not be built (a cell failed, or a bad option)."""


@dataclass(frozen=True)
class ReportResult:
    """What :func:`build_report` wrote.

    Attributes
    ----------
    files : dict
        Format (``"ipynb"``, ``"html"``) → path written.
    seconds : float
        Wall time of the whole build (validation, execution, rendering).
    execute_seconds : float
        Wall time of the notebook's execution alone.
    verdicts : dict
        Check id → verdict, as shown in the report.
    scenario : str
        The scenario's name.
    figures : tuple of str
        The study figures of ``dsclab paper`` found in the output directory and
        embedded (paths relative to it), in the order shown.
    missing : tuple of str
        The study figures not included (no version of them is drawn by the
        report itself), as :meth:`StudyOutputs.missing` names them.

    Examples
    --------
    >>> r = ReportResult({'html': Path('x/derivation.html')}, 1.5, 1.0, {'eq6': 'holds'}, 'paper')
    >>> print(r.report())
    dsclab report: scenario 'paper', 1 checks (1 holds), built in 1.5 s (execution 1.0 s)
      x/derivation.html
    >>> print(ReportResult({}, 1.5, 1.0, {}, 'paper', missing=('tornado.png',)).report())
    ... # doctest: +NORMALIZE_WHITESPACE
    dsclab report: scenario 'paper', 0 checks (), built in 1.5 s (execution 1.0 s)
      study figures not included: tornado.png (dsclab paper --out DIR writes them with the report)
    """

    files: dict[str, Path]
    seconds: float
    execute_seconds: float
    verdicts: dict[str, str] = field(default_factory=dict)
    scenario: str = ""
    figures: tuple[str, ...] = ()
    missing: tuple[str, ...] = ()

    def report(self) -> str:
        """A few lines for the terminal: what was built, how long it took, where."""
        counts: dict[str, int] = {}
        for v in self.verdicts.values():
            counts[v] = counts.get(v, 0) + 1
        head = (f"dsclab report: scenario {self.scenario!r}, {len(self.verdicts)} checks ("
                + ", ".join(f"{n} {v}" for v, n in counts.items())
                + f"), built in {self.seconds:.1f} s (execution {self.execute_seconds:.1f} s)")
        lines = [head]
        if self.figures:
            lines.append(f"  {len(self.figures)} study figures of dsclab paper embedded")
        if self.missing:
            lines.append("  study figures not included: " + ", ".join(self.missing)
                         + " (dsclab paper --out DIR writes them with the report)")
        return "\n".join(lines + [f"  {p}" for p in self.files.values()])


def report_source() -> str:
    """The text of the notebook's jupytext source (``verify/report/derivation.py``)."""
    return SOURCE.read_text(encoding="utf-8")


def parse_formats(text: str | Sequence[str]) -> tuple[str, ...]:
    """Validate a comma-separated list (or sequence) of formats; returns them in :data:`FORMATS` order.

    Examples
    --------
    >>> parse_formats(["html"])
    ('html',)
    >>> parse_formats("pdf")
    Traceback (most recent call last):
    ...
    ValueError: expected a comma-separated list of ipynb, html, got 'pdf'
    """
    items = [t.strip() for t in (text.split(",") if isinstance(text, str) else text)]
    items = [t for t in items if t]
    bad = [t for t in items if t not in FORMATS]
    if bad or not items:
        shown = text if isinstance(text, str) else ",".join(text)
        raise ValueError(f"expected a comma-separated list of {', '.join(FORMATS)}, got {shown!r}")
    return tuple(f for f in FORMATS if f in items)


def notebook_for(scenario_arg: str, *, study_dir: str | None = None,
                 check_records: str | None = None, traces: Mapping[str, str] | None = None):
    """The report notebook (``nbformat`` node) with ``SCENARIO = repr(scenario_arg)`` injected.

    ``scenario_arg`` is a built-in scenario name or the path of a scenario file;
    ``study_dir`` (when given, ``STUDY_DIR = repr(study_dir)`` follows) the
    directory whose ``dsclab paper`` outputs the report shows;
    ``check_records`` (``CHECK_RECORDS``) a JSON file of check records to show
    instead of running the checks, ``traces`` (``TRACES``) the files of runs
    already simulated, by key (``"dsc"``, ``"backstepping"``).  All are only
    ever written as string literals.

    Examples
    --------
    >>> nb = notebook_for('paper')
    >>> tags = [c.metadata.get('tags', []) for c in nb.cells]
    >>> tags.index(['injected-parameters']) == tags.index(['parameters']) + 1
    True
    """
    import jupytext
    import nbformat

    nb = jupytext.reads(report_source(), fmt="py:percent")
    params = [i for i, c in enumerate(nb.cells) if "parameters" in c.metadata.get("tags", [])]
    if len(params) != 1:
        raise ReportError(f"{SOURCE.name}: expected one cell tagged 'parameters', found "
                          f"{len(params)}")
    source = f"SCENARIO = {str(scenario_arg)!r}"
    if study_dir is not None:
        source += f"\nSTUDY_DIR = {str(study_dir)!r}"
    if check_records is not None:
        source += f"\nCHECK_RECORDS = {str(check_records)!r}"
    if traces:
        source += "\nTRACES = {" + ", ".join(f"{str(k)!r}: {str(v)!r}"
                                           for k, v in traces.items()) + "}"
    cell = nbformat.v4.new_code_cell(source, metadata={"tags": ["injected-parameters"]})
    nb.cells.insert(params[0] + 1, cell)
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3 (ipykernel)",
                                 "language": "python"}
    nb.metadata["language_info"] = {"name": "python"}
    nb.metadata.pop("jupytext", None)
    return nb


def _kernelspec_dir(root: Path) -> Path:
    kdir = root / "kernels" / KERNEL_NAME
    kdir.mkdir(parents=True)
    spec = {"argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
            "display_name": f"dsclab ({platform.python_implementation()} "
                            f"{platform.python_version()})",
            "language": "python", "metadata": {"debugger": False}}
    (kdir / "kernel.json").write_text(json.dumps(spec), encoding="utf-8")
    return kdir.parent


def _progress_hook(nb, stream):
    total = sum(1 for c in nb.cells if c.cell_type == "code")
    seen = {"n": 0, "t": time.perf_counter()}

    def on_cell_start(cell, cell_index):
        if cell.cell_type != "code":
            return
        seen["n"] += 1
        first = next((ln for ln in cell.source.splitlines() if ln.strip()), "")
        print(f"  report: cell {seen['n']}/{total} ({time.perf_counter() - seen['t']:.0f} s) "
              f"{first[:60]}", file=stream, flush=True)
    return on_cell_start


def execute_notebook(nb, *, cwd: str | Path | None = None, timeout: int = CELL_TIMEOUT,
                     progress: bool = False):
    """Execute ``nb`` in place on a fresh kernel of ``sys.executable``; returns ``nb``.

    Raises
    ------
    ReportError
        When a cell raises (the message names the cell and the error); the
        outputs up to the failing cell stay in ``nb``.
    """
    from jupyter_client.kernelspec import KernelSpecManager
    from jupyter_client.manager import AsyncKernelManager
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError

    with tempfile.TemporaryDirectory(prefix="dsclab-kernel-") as tmp:
        ksm = KernelSpecManager(kernel_dirs=[str(_kernelspec_dir(Path(tmp)))])
        # ipc sockets in the temporary directory: no TCP port is opened
        km = AsyncKernelManager(kernel_name=KERNEL_NAME, kernel_spec_manager=ksm,
                                transport="ipc", ip=str(Path(tmp) / "kernel"),
                                connection_file=str(Path(tmp) / "kernel.json"))
        env = dict(os.environ, IPYTHONDIR=str(Path(tmp) / "ipython"), MPLBACKEND="Agg",
                   PYDEVD_DISABLE_FILE_VALIDATION="1")
        client = NotebookClient(nb, km=km, timeout=timeout, allow_errors=False,
                                kernel_name=KERNEL_NAME, record_timing=True,
                                resources={"metadata": {"path": str(cwd or tmp)}})
        if progress:
            client.on_cell_start = _progress_hook(nb, sys.stderr)
        try:
            client.execute(env=env, cleanup_kc=True)
        except CellExecutionError as exc:
            text = str(exc).strip().splitlines()
            raise ReportError("a cell of the report failed: "
                              + (text[-1] if text else type(exc).__name__)) from exc
    return nb


def _verdicts(nb) -> dict[str, str]:
    from .notebook import CHECK_MIME
    out = {}
    for cell in nb.cells:
        for o in cell.get("outputs", []):
            rec = o.get("data", {}).get(CHECK_MIME)
            if rec:
                out[str(rec["id"])] = str(rec["verdict"])
    return out


def _embedded_files(nb) -> tuple[str, ...]:
    from .study_figures import FILE_KEY
    return tuple(str(o["metadata"]["image/png"][FILE_KEY]) for cell in nb.cells
                 for o in cell.get("outputs", [])
                 if FILE_KEY in ((o.get("metadata") or {}).get("image/png") or {}))


def _study_dir_arg(out: Path, tmp: Path) -> str:
    """What the notebook reads as ``STUDY_DIR``: a link in the kernel's directory to ``out``
    (so that no path of this machine is written into the report), or ``out`` itself."""
    link = tmp / "outputs"
    try:
        link.symlink_to(out.resolve(), target_is_directory=True)
    except (OSError, NotImplementedError):
        return str(out.resolve())
    return link.name


def _scenario_arg(scenario: str | Path | Scenario, tmp: Path) -> tuple[str, str]:
    """(value of SCENARIO, scenario name), validated; a Scenario object is written to ``tmp``."""
    if isinstance(scenario, Scenario):
        if scenario.name in BUILTIN_SCENARIOS and Scenario.load(scenario.name) == scenario:
            return scenario.name, scenario.name
        path = tmp / "scenario.toml"
        scenario.to_toml(path)
        Scenario.load(path)  # the file must read back
        return str(path), scenario.name
    loaded = Scenario.load(scenario)           # raises ScenarioError for a bad name or file
    if str(scenario) in BUILTIN_SCENARIOS:
        return str(scenario), loaded.name
    return str(Path(scenario).resolve()), loaded.name


#: The runs :func:`build_report` accepts already simulated (``traces``): the scenario with
#: the DSC controller, and with the backstepping baseline.
TRACE_KEYS = ("dsc", "backstepping")


def _precomputed(tmp: Path, traces: Mapping[str, Any] | None,
                 checks: Any) -> tuple[str | None, dict[str, str]]:
    """Write (or link) the precomputed inputs into the kernel's directory ``tmp``:
    (CHECK_RECORDS, TRACES) as file names relative to it."""
    from ..studies.check_cache import record_of_result
    from ..sim.trace import Trace
    names: dict[str, str] = {}
    for key, value in (traces or {}).items():
        if key not in TRACE_KEYS:
            raise ReportError(f"traces: expected keys among {', '.join(TRACE_KEYS)}, "
                              f"got {key!r}")
        target = tmp / f"trace-{key}.npz"
        if isinstance(value, Trace):
            value.save(target)
        else:
            try:
                target.symlink_to(Path(value).resolve())
            except (OSError, NotImplementedError):
                import shutil
                shutil.copyfile(value, target)
        names[key] = target.name
    if checks is None:
        return None, names
    results = checks.results if hasattr(checks, "results") else checks
    records = [record_of_result(r) if hasattr(r, "to_dict") else dict(r) for r in results]
    (tmp / "check-records.json").write_text(json.dumps(records, ensure_ascii=False),
                                           encoding="utf-8")
    return "check-records.json", names


def build_report(scenario: str | Path | Scenario = "paper", out: str | Path = "out/report", *,
                 formats: Sequence[str] | str = FORMATS, progress: bool = False,
                 timeout: int = CELL_TIMEOUT, force: bool = False,
                 traces: Mapping[str, Any] | None = None,
                 checks: Any = None) -> ReportResult:
    """Execute the derivation notebook for ``scenario`` and write it to ``out``.

    Parameters
    ----------
    scenario
        A built-in scenario name (``"paper"``, ``"paper-noise-free"``), the
        path of a scenario TOML file, or a :class:`Scenario`.
    out
        Output directory (created): ``derivation.ipynb``, ``derivation.html``.
        The study figures ``dsclab paper`` wrote there for the same scenario
        (:data:`~dsclab.verify.report.study_figures.STUDY_FIGURES`) are embedded
        in their sections; the page names those it does not find.
    formats
        Which files to write (:data:`FORMATS`; a list or ``"ipynb,html"``).
    progress
        Name each cell on stderr as it starts.
    timeout
        Per-cell time limit (s).
    force
        Overwrite a report already in ``out`` (the ``derivation.*`` files of the
        requested formats); without it such a directory is refused before
        anything runs, as ``dsclab codegen`` and ``dsclab sweep`` do.
    traces
        Runs already simulated, shown instead of simulating again: ``"dsc"``
        (``scenario`` with the DSC controller) and/or ``"backstepping"`` (with the
        backstepping baseline), each a :class:`~dsclab.verify.sim.trace.Trace` or
        the path of its ``trace.npz``.  The caller vouches that they are runs of
        exactly those scenarios (``dsclab paper`` hands over its own).
    checks
        Check results already computed (a
        :class:`~dsclab.verify.studies.checks.CheckReport`, or a sequence of
        results or of their records), shown instead of running those checks
        again; a check not among them is run.

    Returns
    -------
    ReportResult

    Raises
    ------
    dsclab.design.errors.ScenarioError
        For an invalid scenario (before anything runs).
    dsclab.design.errors.OutputError
        When ``out`` cannot be used (a file, not writable) or already holds a
        report and ``force`` is false (before anything runs).
    ReportError
        When a cell fails (the partly executed notebook is still written as
        ``derivation.ipynb`` when that format is requested) or the HTML cannot
        be rendered.
    """
    import nbformat

    from .html_page import ReportRenderError, external_references, render_html

    t0 = time.perf_counter()
    formats = parse_formats(formats)
    out = Path(out)
    with tempfile.TemporaryDirectory(prefix="dsclab-report-") as tmp:
        arg, name = _scenario_arg(scenario, Path(tmp))
        prepare_output_dir(out, force=force, owned=[f"derivation.{f}" for f in formats],
                           what="a report")
        check_records, trace_files = _precomputed(Path(tmp), traces, checks)
        nb = notebook_for(arg, study_dir=_study_dir_arg(out, Path(tmp)),
                          check_records=check_records, traces=trace_files)
        nb.metadata["dsclab"] = {"scenario": name, "dsclab": metadata.version("dsclab"),
                                 "python": platform.python_version()}
        files: dict[str, Path] = {}
        t_exec = time.perf_counter()
        try:
            execute_notebook(nb, cwd=tmp, timeout=timeout, progress=progress)
        except ReportError:
            if "ipynb" in formats:
                nbformat.write(nb, out / "derivation.ipynb")
            raise
        execute_seconds = time.perf_counter() - t_exec
    if "ipynb" in formats:
        files["ipynb"] = out / "derivation.ipynb"
        nbformat.write(nb, files["ipynb"])
    if "html" in formats:
        try:
            page = render_html(nb)
        except ReportRenderError as exc:
            raise ReportError(f"derivation.html: {exc}") from exc
        remote = external_references(page)
        if remote:  # the page must display without a network
            raise ReportError(f"derivation.html would load {remote[0][2]!r} "
                              f"(<{remote[0][0]} {remote[0][1]}>)")
        files["html"] = out / "derivation.html"
        files["html"].write_text(page, encoding="utf-8")
    from .study_figures import StudyOutputs
    missing = tuple(StudyOutputs(out, scenario=name).missing())
    return ReportResult(files, time.perf_counter() - t0, execute_seconds, _verdicts(nb), name,
                        figures=_embedded_files(nb), missing=missing)


# --------------------------------------------------------------------------------------
# command line and main job
# --------------------------------------------------------------------------------------
