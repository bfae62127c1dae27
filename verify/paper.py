"""``dsclab paper``: the main job — reproduce Section IV of the paper.

Runs the paper scenario with the disturbance (as in the paper) and without,
draws Fig. 2 and Fig. 3 with the digitized paper curves overlaid, and writes
the rms difference per panel.  Later features add a step to :data:`PAPER_STEPS`.

Output directory layout::

    DIR/fig2.png, DIR/fig3.png          noisy run (solid), noise-free run (dashed), paper (markers,
                                        only when the scenario tracks the paper's reference
                                        from its initial state);
                                        Fig. 2(b)-(d) also backstepping (dash-dot), as in the paper
    DIR/noise/trace.npz, summary.json   the paper's run, τ_d ~ N(0, 0.5)
    DIR/noise-free/trace.npz, ...       the same without disturbance
    DIR/backstepping/trace.npz, ...     the paper's run with the backstepping baseline
    DIR/comparison.txt, comparison.json  rms difference to the digitized curves per panel, as a
                                        ratio to the reading uncertainty, flagged above 3x
    DIR/checks.txt, checks.json         ``dsclab check``: every derivation step with its verdict
    DIR/complexity.txt, .json, .png     Remark 3 measured: DSC vs backstepping, level by level
    DIR/adaptation.txt, .json, .png     Remark 6: sigma-mod, e-mod, projection over 600 s
    DIR/analysis.txt, .json, filters.png  poles at the point the run reaches and at the σ-equilibrium
    DIR/sweep/results.csv, meta.json, plots/   one-at-a-time sweep of every gain (×1/2 … ×2)
    DIR/sensitivity_local.txt, .json, tornado.png  d ln J / d ln p of every metric (reverse AD)
    DIR/remark5.txt, .json, .png        Remark 5: each piece swept alone, refined to 5 % and
                                        replicated over 3 seeds; verdicts checked against the data
    DIR/guarantee.txt, .json, .png      Theorem 1 in numbers: ζ, ε, V(0), p1, p2, the verdict,
                                        and V, V̇ along the noisy run against (39)
    DIR/tune/tuned.toml, tune.txt, .json, convergence.png, before_after.png
                                        all 17 gains tuned with exact gradients (bounded: 1
                                        start, 20 iterations), re-simulated on unseen seeds
    DIR/fit/comparison.txt, .json,      the shipped paper-fitted scenario (inferred by dsclab fit,
      fit_fig2.png, fit_fig3.png,       not re-fitted) beside the stated run: per panel rms /
      inferred.json, fitted/            reading uncertainty of both, the mean of ratio² and its
                                        reduction; Fig. 2/3 overlays; the shipped fit.json; only
                                        when the scenario tracks the paper's reference
    DIR/examples/<name>/ (figure8, waypoints): trace, summary, fig2, fig3, drive.png;
      examples.txt, .json               the shipped path examples: errors after the transient
    DIR/antiwindup/antiwindup.txt, .json, .png  u_max 12 V and 24 V, adaptation running or frozen
                                        while clamped, against the unconstrained run
    DIR/sample-rate/sample_rate.txt, .json, .png  the slowest controller rate within 1.5x the
                                        continuous controller's rms position error
    DIR/derivation.ipynb, .html         the derivation walked through, derived and checked
    DIR/summary.txt                     what was run and what came out, with a per-step timing table
    DIR/paper.json                      the same timings, the machine and the date they were measured on

Examples
--------
>>> [name for name, _ in PAPER_STEPS]  # doctest: +NORMALIZE_WHITESPACE
['simulate', 'compare with the digitized paper curves', 'machine-check the derivation',
 'measure Remark 3 (complexity)', 'Remark 6 adaptation study (600 s)',
 'linearize at the reached point and the σ-equilibrium', 'one-at-a-time gain sweep (85 runs)',
 'local sensitivity of every metric to every gain (AD)',
 'Remark 5 by simulation (one-gain sweeps)', 'Theorem 1 in numbers (dsclab guarantee)',
 'a tuned design of all 17 gains (dsclab tune, bounded)',
 'the fitted scenario beside the stated one (paper-fitted, inferred by dsclab fit)',
 'your path: the shipped figure-8 and waypoint examples',
 'actuator limits at 12 V and 24 V, with and without anti-windup (dsclab antiwindup)',
 'the slowest controller rate (dsclab sample-rate)', 'derivation report (notebook + HTML)']
"""

from __future__ import annotations

import os
import platform
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable

from ..design.outdir import prepare_output_dir
from ..design.scenario import Scenario
from .paper_steps import (PaperContext, _step_adaptation, _step_analyze, _step_check,
                          _step_compare, _step_complexity, _step_sensitivity, _step_simulate,
                          paper_fit_step, paper_guarantee_step, paper_remark5_step,
                          paper_report_step,
                          paper_sweep_step, paper_tune_step)
from .paper_realism import paper_antiwindup_step, paper_examples_step, paper_sample_rate_step
from .run import RunResult, write_json

__all__ = ["PaperContext", "PaperResult", "PAPER_STEPS", "PAPER_DEPENDS", "run_paper",
           "paper_sweep_step", "paper_remark5_step", "paper_report_step", "paper_fit_step",
           "FIT_STEP", "machine_description",
           "timing_table", "schedule", "default_jobs"]


#: The name of the step that shows the shipped fit beside the stated run.
FIT_STEP = "the fitted scenario beside the stated one (paper-fitted, inferred by dsclab fit)"

#: The main job, in order: (name, step).  Each step reads and extends the context.
PAPER_STEPS: list[tuple[str, Callable[[PaperContext], None]]] = [
    ("simulate", _step_simulate),
    ("compare with the digitized paper curves", _step_compare),
    ("machine-check the derivation", _step_check),
    ("measure Remark 3 (complexity)", _step_complexity),
    ("Remark 6 adaptation study (600 s)", _step_adaptation),
    ("linearize at the reached point and the σ-equilibrium", _step_analyze),
    ("one-at-a-time gain sweep (85 runs)", paper_sweep_step),
    ("local sensitivity of every metric to every gain (AD)", _step_sensitivity),
    ("Remark 5 by simulation (one-gain sweeps)", paper_remark5_step),
    ("Theorem 1 in numbers (dsclab guarantee)", paper_guarantee_step),
    ("a tuned design of all 17 gains (dsclab tune, bounded)", paper_tune_step),
    (FIT_STEP, paper_fit_step),
    ("your path: the shipped figure-8 and waypoint examples", paper_examples_step),
    ("actuator limits at 12 V and 24 V, with and without anti-windup (dsclab antiwindup)",
     paper_antiwindup_step),
    ("the slowest controller rate (dsclab sample-rate)", paper_sample_rate_step),
    ("derivation report (notebook + HTML)", paper_report_step),
]


def machine_description() -> dict[str, object]:
    """Where timings were measured: processor, cores, OS, Python (for ``paper.json``).

    Examples
    --------
    >>> sorted(machine_description())
    ['cores', 'processor', 'python', 'system']
    """
    proc = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            names = [ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")]
        proc = names[0] if names else proc
    except OSError:
        pass
    return {"processor": proc, "cores": os.cpu_count() or 1,
            "system": f"{platform.system()} {platform.release()}",
            "python": platform.python_version()}


@dataclass
class PaperResult:
    """What :func:`run_paper` did.

    Attributes
    ----------
    out, files, lines
        The output directory, the files written (name → path) and the summary text.
    seconds
        Wall time of the whole job.
    steps
        ``(step name, seconds)`` in the order of :data:`PAPER_STEPS`.
    """

    out: Path
    files: dict[str, Path]
    lines: list[str]
    seconds: float
    steps: list[tuple[str, float]] = field(default_factory=list)

    def report(self) -> str:
        """The summary text (also written to ``DIR/summary.txt``)."""
        return "\n".join(self.lines)


def timing_table(steps: list[tuple[str, float]], total: float, *, jobs: int = 1) -> list[str]:
    r"""The per-step timing lines printed at the end of the job.

    ``total`` is the wall time of the whole job; with ``jobs`` > 1 processes the
    steps overlap, so the table also gives their sum (the percentages are of it).
    The name column is 54 characters wide, or wider for a longer step name.

    Examples
    --------
    >>> print("\n".join(timing_table([("simulate", 1.25), ("check", 30.0)], 31.5)))
    # time per step
      simulate                                                 1.2 s    4 %
      check                                                   30.0 s   95 %
      total                                                   31.5 s
    >>> print("\n".join(timing_table([("simulate", 1.25), ("check", 30.0)], 30.5, jobs=2)))
    # time per step (2 processes: steps overlap)
      simulate                                                 1.2 s    4 %
      check                                                   30.0 s   96 %
      sum of the steps                                        31.2 s
      total (wall time)                                       30.5 s
    """
    w = max([54, *(len(name) + 2 for name, _ in steps)])
    if jobs == 1:
        lines = ["# time per step"]
        for name, sec in steps:
            lines.append(f"  {name:<{w}}{sec:>6.1f} s {100 * sec / total if total else 0:>4.0f} %")
        lines.append(f"  {'total':<{w}}{total:>6.1f} s")
        return lines
    busy = sum(sec for _, sec in steps)
    lines = [f"# time per step ({jobs} processes: steps overlap)"]
    for name, sec in steps:
        lines.append(f"  {name:<{w}}{sec:>6.1f} s {100 * sec / busy if busy else 0:>4.0f} %")
    lines.append(f"  {'sum of the steps':<{w}}{busy:>6.1f} s")
    lines.append(f"  {'total (wall time)':<{w}}{total:>6.1f} s")
    return lines


#: What each step needs from the steps before it (by name); a step not named needs nothing.
#: The report embeds every study's outputs, so it comes last.
PAPER_DEPENDS: dict[str, tuple[str, ...]] = {
    "compare with the digitized paper curves": ("simulate",),
    "linearize at the reached point and the σ-equilibrium": ("simulate",),
    "Theorem 1 in numbers (dsclab guarantee)": ("simulate",),
    FIT_STEP: ("simulate",),
    "derivation report (notebook + HTML)": tuple(
        name for name, _ in PAPER_STEPS if name != "derivation report (notebook + HTML)"),
}
#: Rough warm seconds of each step, to start the long ones first (only the order matters).
_COST = {"Remark 5 by simulation (one-gain sweeps)": 100.0,
         "measure Remark 3 (complexity)": 20.0, "simulate": 12.0,
         "Remark 6 adaptation study (600 s)": 15.0,
         "one-at-a-time gain sweep (85 runs)": 14.0,
         "linearize at the reached point and the σ-equilibrium": 10.0,
         "local sensitivity of every metric to every gain (AD)": 7.0,
         "a tuned design of all 17 gains (dsclab tune, bounded)": 30.0,
         "Theorem 1 in numbers (dsclab guarantee)": 8.0, FIT_STEP: 8.0,
         "your path: the shipped figure-8 and waypoint examples": 20.0,
         "actuator limits at 12 V and 24 V, with and without anti-windup (dsclab antiwindup)":
             25.0,
         "the slowest controller rate (dsclab sample-rate)": 35.0}
#: Steps run in the main process (the report starts a kernel of its own: a Ctrl-C must
#: reach it there).
_IN_PARENT = ("derivation report (notebook + HTML)",)


def schedule(steps: list[tuple[str, Callable]] | None = None,
             depends: dict[str, tuple[str, ...]] | None = None) -> list[list[str]]:
    """The steps in waves: each wave needs only the waves before it (long steps first).

    Examples
    --------
    >>> waves = schedule()
    >>> waves[0][:2], waves[-1]
    (['Remark 5 by simulation (one-gain sweeps)', \
'the slowest controller rate (dsclab sample-rate)'], ['derivation report (notebook + HTML)'])
    >>> schedule([('a', None), ('b', None)], {'a': ('b',), 'b': ('a',)})
    Traceback (most recent call last):
    ...
    ValueError: the steps a, b depend on each other
    """
    steps = PAPER_STEPS if steps is None else steps
    depends = PAPER_DEPENDS if depends is None else depends
    left, done, waves = [n for n, _ in steps], set(), []
    while left:
        ready = [n for n in left if set(depends.get(n, ())) <= done]
        if not ready:
            raise ValueError(f"the steps {', '.join(left)} depend on each other")
        ready.sort(key=lambda n: -_COST.get(n, 1.0))
        waves.append(ready)
        done.update(ready)
        left = [n for n in left if n not in done]
    return waves


@dataclass
class _StepOutput:
    """What a step run in a worker hands back: its additions to the context, and its time."""

    files: dict[str, Path]
    lines: list[str]
    seconds: float
    runs: dict[str, RunResult] | None = None
    check_records: list[dict] | None = None
    error: tuple | None = None   # (module, class name, args, attributes, traceback text)


def _pack_error(exc: BaseException) -> tuple:
    """An exception as plain data: its class by name, args and attributes (picklable ones)."""
    import pickle
    import traceback
    state = {}
    for k, v in vars(exc).items():
        try:
            pickle.dumps(v)
        except Exception:   # an attribute that cannot travel is left behind
            continue
        state[k] = v
    try:
        pickle.dumps(exc.args)
        args = exc.args
    except Exception:
        args = tuple(str(a) for a in exc.args)
    return (type(exc).__module__, type(exc).__qualname__, args, state,
            "".join(traceback.format_exception(exc)))


def _unpack_error(packed: tuple) -> BaseException:
    """The exception of :func:`_pack_error`, of the same class, with a note of where it came
    from (a class that cannot be found becomes a ``RuntimeError`` with its text)."""
    import importlib
    module, qualname, args, state, text = packed
    try:
        cls = importlib.import_module(module)
        for part in qualname.split("."):
            cls = getattr(cls, part)
        if not (isinstance(cls, type) and issubclass(cls, BaseException)):
            raise TypeError(qualname)
        exc = cls.__new__(cls)
        exc.args = args
        exc.__dict__.update(state)
    except Exception:
        exc = RuntimeError(f"{module}.{qualname}: {args}")
    exc.add_note("raised in a worker process of dsclab paper:\n" + text.rstrip())
    return exc


def _run_step(name: str, scenario: Scenario, out: Path, progress: bool,
              runs: dict[str, RunResult]) -> _StepOutput:
    """Run the step ``name`` in a fresh context (with the simulate step's ``runs``)."""
    step = dict(PAPER_STEPS)[name]
    ctx = PaperContext(scenario=scenario, out=out, progress=progress, runs=dict(runs))
    ts = time.perf_counter()
    try:
        step(ctx)
    except Exception as exc:   # handed to the main job, which raises it
        return _StepOutput({}, [], time.perf_counter() - ts, error=_pack_error(exc))
    return _StepOutput(ctx.files, ctx.lines, time.perf_counter() - ts,
                       runs=ctx.runs if name == "simulate" else None,
                       check_records=ctx.check_records)


def _start_method() -> str:
    """``fork`` on Linux when this process runs no other thread, else ``spawn``."""
    from .sim.workers import start_method
    return start_method()


def _run_parallel(ctx: PaperContext, jobs: int) -> dict[str, _StepOutput]:
    """Every step, ``jobs`` at a time in worker processes (the report in this one), as soon
    as what it needs is done; the outputs by step name."""
    from concurrent.futures import FIRST_COMPLETED, wait

    from .sim.workers import process_pool
    order = [n for wave in schedule() for n in wave]
    outputs: dict[str, _StepOutput] = {}
    # the workers ignore Ctrl-C (the main job handles it) and exit with the main job
    pool = process_pool(jobs, method=_start_method())
    running: dict = {}
    try:
        while len(outputs) < len(order):
            ready = [n for n in order if n not in outputs and n not in running.values()
                     and set(PAPER_DEPENDS.get(n, ())) <= set(outputs)]
            for name in ready:
                if name in _IN_PARENT or len(running) >= jobs:
                    continue
                running[pool.submit(_run_step, name, ctx.scenario, ctx.out, ctx.progress,
                                    ctx.runs)] = name
            if not running:
                name = next(n for n in ready if n in _IN_PARENT)
                outputs[name] = _in_parent(ctx, name, outputs)
                continue
            done, _ = wait(list(running), return_when=FIRST_COMPLETED)
            for fut in done:
                name = running.pop(fut)
                result = fut.result()
                if result.error is not None:
                    raise _unpack_error(result.error)
                outputs[name] = result
                if result.runs is not None:
                    ctx.runs.update(result.runs)
                    ctx.files.update({k: v for k, v in result.files.items() if "/" in k})
                if result.check_records is not None:
                    ctx.check_records = result.check_records
    except BaseException:
        for proc in list(getattr(pool, "_processes", {}).values()):
            proc.terminate()   # a Ctrl-C or a failed step stops the others now
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    return outputs


def _in_parent(ctx: PaperContext, name: str, outputs: dict[str, _StepOutput]) -> _StepOutput:
    """Run a step in this process, on the files of every step before it in :data:`PAPER_STEPS`."""
    sub = PaperContext(scenario=ctx.scenario, out=ctx.out, progress=ctx.progress,
                       runs=dict(ctx.runs), check_records=ctx.check_records)
    for n, _ in PAPER_STEPS:
        if n in outputs:
            sub.files.update(outputs[n].files)
    before = set(sub.files)
    ts = time.perf_counter()
    dict(PAPER_STEPS)[name](sub)
    return _StepOutput({k: v for k, v in sub.files.items() if k not in before}, sub.lines,
                       time.perf_counter() - ts)


def default_jobs() -> int:
    """Worker processes of the main job by default: 2, or 1 on a single core."""
    return max(1, min(2, os.cpu_count() or 1))


def run_paper(scenario: Scenario, out: str | Path, *, progress: bool = False,
              jobs: int | None = None) -> PaperResult:
    """Run every step of :data:`PAPER_STEPS` for ``scenario`` into ``out``.

    ``out`` is claimed first (:func:`~dsclab.design.outdir.prepare_output_dir`: a
    file, or a directory that cannot be created or written, raises
    :class:`~dsclab.design.errors.OutputError` before anything runs).  Running the
    job again into the same directory is the normal use: it rewrites its own files
    there (the sweep starts over, the report is rebuilt) and leaves others alone.

    ``jobs`` worker processes (default :func:`default_jobs`) run the steps that do
    not need each other at the same time (:data:`PAPER_DEPENDS`, :func:`schedule`);
    ``jobs=1`` runs them one after the other in this process.  Either way the
    summary and the files are in the order of :data:`PAPER_STEPS`, a step's error
    is raised here as the same exception type, and a Ctrl-C stops every worker.
    The summary ends with the time of each step and the wall time of the whole job;
    ``paper.json`` records those timings with the machine
    (:func:`machine_description`) and the date.
    """
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise ValueError(f"jobs: expected a whole number ≥ 1, got {jobs!r}")
    jobs = default_jobs() if jobs is None else jobs
    t0 = time.perf_counter()
    started = datetime.now(timezone.utc)
    ctx = PaperContext(scenario=scenario, out=prepare_output_dir(out), progress=progress)
    ctx.lines.append(f"dsclab paper: scenario {scenario.name!r} "
                     f"({scenario.simulation.integrator}, dt = {scenario.simulation.dt} s, "
                     f"{scenario.simulation.duration} s)")
    steps = []
    if jobs == 1:
        for name, step in PAPER_STEPS:
            ts = time.perf_counter()
            step(ctx)
            steps.append((name, time.perf_counter() - ts))
    else:
        outputs = _run_parallel(ctx, jobs)
        ctx.files = {}
        for name, _ in PAPER_STEPS:
            ctx.files.update(outputs[name].files)
            ctx.lines += outputs[name].lines
            steps.append((name, outputs[name].seconds))
    seconds = time.perf_counter() - t0
    ctx.files["paper.json"] = write_json(ctx.out / "paper.json", {
        "scenario": scenario.name, "date": started.strftime("%Y-%m-%d"),
        "started": started.isoformat(timespec="seconds"), "machine": machine_description(),
        "seconds": seconds, "jobs": jobs, "steps_seconds": sum(s for _, s in steps),
        "steps": [{"name": n, "seconds": s} for n, s in steps]})
    ctx.lines.append("")
    ctx.lines += timing_table(steps, seconds, jobs=jobs)
    ctx.lines.append("")
    ctx.lines.append(f"done in {seconds:.1f} s; outputs in {ctx.out}:")
    ctx.lines += [f"  {p}" for p in ctx.files.values()]
    (ctx.out / "summary.txt").write_text("\n".join(ctx.lines) + "\n", encoding="utf-8")
    return PaperResult(ctx.out, ctx.files, ctx.lines, seconds, steps)
