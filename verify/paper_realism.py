"""The steps of ``dsclab paper`` beyond the paper: other paths, actuator limits, controller rate.

Issue 17 asks what a robotics engineer asks before putting the generated C on
a robot.  Three steps of the main job answer it for the shipped scenarios:

:func:`paper_examples_step`
    the shipped path examples (``figure8``: a lemniscate; ``waypoints``: a
    smoothed path through waypoints) simulated with the paper's robot and gains,
    into ``DIR/examples/<name>/`` (trace, summary, Fig. 2, Fig. 3, the drive
    figure), with their tracking errors after the transient in
    ``DIR/examples/examples.json`` and ``examples.txt``.
:func:`paper_antiwindup_step`
    ``dsclab antiwindup`` on the job's scenario: u_max = 12 V and 24 V, with and
    without frozen adaptation, into ``DIR/antiwindup/``.
:func:`paper_sample_rate_step`
    ``dsclab sample-rate`` on the job's scenario: the slowest controller rate whose
    rms position error stays within 1.5× the continuous controller's, into
    ``DIR/sample-rate/``.

Examples
--------
>>> EXAMPLES
('figure8', 'waypoints')
>>> example_row_text({"scenario": "figure8", "reference": "lemniscate", "t_settle": 20.0,
...     "rms_position": 0.0012, "max_position": 0.003, "rms_S11": 1e-3, "rms_S12": 2e-4,
...     "rms_Sbar13": 5e-3, "max_abs_u": 26.0, "max_abs_u_late": 4.2, "diverged": None})
'figure8    lemniscate   rms 0.0012 m, max 0.003 m after 20 s; S11 0.001 m, S12 0.0002 m, Sbar13 0.005 rad; max |u| 26 V (4.2 V after 20 s)'
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..design.scenario import BUILTIN_SCENARIOS, Scenario
from .paper_steps import PaperContext
from .run import run_simulation, write_json
from .sim.errors import DivergenceError, IntegratorError

__all__ = ["EXAMPLES", "paper_examples_step", "example_row", "example_row_text",
           "paper_sample_rate_step", "paper_antiwindup_step"]

#: The shipped path examples the main job runs (built-in scenario names).
EXAMPLES = ("figure8", "waypoints")


def example_row(scenario: Scenario, run) -> dict:
    """The tracking errors of one example run after ``t_settle`` (JSON-ready).

    ``rms_position`` and ``max_position`` are of ‖(x − x_r, y − y_r)‖ = ‖(S11, S12)‖
    (:func:`~dsclab.verify.sim.metrics.position_error_series`) over
    t ≥ t_settle; the S rows are those of ``summary.json``.
    """
    from .sim.metrics import position_error_series
    s, tr = run.summary, run.trace
    late = tr.t >= s["t_settle"]
    err = position_error_series(tr)[late]
    return {"scenario": scenario.name, "reference": getattr(scenario.reference, "kind",
                                                            "segments"),
            "t_settle": s["t_settle"],
            "rms_position": float(np.sqrt(np.mean(err ** 2))) if err.size else None,
            "max_position": float(np.max(err)) if err.size else None,
            "rms_S11": s["S11"]["rms"], "rms_S12": s["S12"]["rms"],
            "rms_Sbar13": s["Sbar13"]["rms"], "max_abs_u": s["max_abs_u"],
            "max_abs_u_late": s["max_abs_u_late"], "integrator": s.get("integrator"),
            "dt": s.get("dt"), "duration": s.get("duration"), "diverged": None}


def example_row_text(row: dict) -> str:
    """One line of ``examples.txt`` for a row of :func:`example_row`."""
    head = f"{row['scenario']:10s} {row['reference']:12s}"
    if row.get("diverged"):
        d = row["diverged"]
        return f"{head} diverged at t = {d['time']:.4g} s ({d['signal']})"
    if row["rms_position"] is None:
        return f"{head} no sample after {row['t_settle']:g} s"
    return (f"{head} rms {row['rms_position']:.3g} m, max {row['max_position']:.3g} m after "
            f"{row['t_settle']:g} s; S11 {row['rms_S11']:.3g} m, S12 {row['rms_S12']:.3g} m, "
            f"Sbar13 {row['rms_Sbar13']:.3g} rad; max |u| {row['max_abs_u']:.3g} V "
            f"({row['max_abs_u_late']:.3g} V after {row['t_settle']:g} s)")


def _folder(name: str) -> str:
    """The output folder of an example: a built-in name, or a scenario file's stem made safe.

    Examples
    --------
    >>> _folder("figure8"), _folder("/some/where/../my robot.toml")
    ('figure8', 'my_robot')
    """
    stem = name if name in BUILTIN_SCENARIOS else Path(name).stem
    return re.sub(r"[^A-Za-z0-9_.-]", "_", stem).strip(".") or "example"


def paper_examples_step(ctx: PaperContext, *, names: tuple[str, ...] = EXAMPLES) -> None:
    """The ``dsclab paper`` step: simulate the shipped path examples into ``DIR/examples``.

    ``names`` are built-in scenario names or scenario files.  A diverged example
    is reported (time and signal) and the step goes on.
    """
    out = ctx.out / "examples"
    rows = []
    for name in names:
        scenario = Scenario.load(name)
        folder = _folder(name)
        try:
            run = run_simulation(scenario, out / folder, progress=ctx.progress)
        except (DivergenceError, IntegratorError) as exc:
            rows.append({"scenario": scenario.name, "reference": getattr(scenario.reference, "kind",
                                                                  "segments"),
                         "diverged": {"time": exc.time, "signal": getattr(exc, "signal", None),
                                      "message": str(exc)}})
            continue
        ctx.files.update({f"examples/{folder}/{k}": v for k, v in run.files.items()})
        rows.append(example_row(scenario, run))
    ctx.files["examples/examples.json"] = write_json(out / "examples.json", {"examples": rows})
    text = "\n".join(example_row_text(r) for r in rows) + "\n"
    (out / "examples.txt").write_text(text, encoding="utf-8")
    ctx.files["examples/examples.txt"] = out / "examples.txt"
    ctx.lines.append("")
    ctx.lines.append("# your path: the shipped examples with the paper's robot and gains "
                     "(position error ‖(x − x_r, y − y_r)‖)")
    ctx.lines += text.splitlines()


def paper_sample_rate_step(ctx: PaperContext) -> None:
    """The ``dsclab paper`` step: :func:`~dsclab.verify.studies.sample_rate.sample_rate` with
    its defaults (factor 1.5, after 20 s, up to 50 ms) into ``DIR/sample-rate``."""
    from .studies.sample_rate import sample_rate
    scenario = ctx.scenario.with_controller(kind="dsc")
    result = sample_rate(scenario, progress=ctx.progress)
    for name, path in result.save(ctx.out / "sample-rate").items():
        ctx.files[f"sample-rate/{name}"] = path
    ctx.lines.append("")
    ctx.lines.append("# the controller at its own rate (dsclab sample-rate)")
    ctx.lines.append(result.statement())


def paper_antiwindup_step(ctx: PaperContext) -> None:
    """The ``dsclab paper`` step: :func:`~dsclab.verify.studies.antiwindup.antiwindup` at its
    default limits (12 V, 24 V) into ``DIR/antiwindup``."""
    from .studies.antiwindup import antiwindup
    result = antiwindup(ctx.scenario.with_controller(kind="dsc"), progress=ctx.progress)
    for name, path in result.save(ctx.out / "antiwindup").items():
        ctx.files[f"antiwindup/{name}"] = path
    ctx.lines.append("")
    ctx.lines.append("# actuator limits and anti-windup (dsclab antiwindup); Theorem 1 assumes "
                     "no limits")
    ctx.lines += result.notes()
