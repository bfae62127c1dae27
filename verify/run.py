"""One simulation run written to disk: trace, summary and figures.

Examples
--------
>>> import tempfile
>>> from dsclab.design.scenario import Scenario
>>> s = Scenario.load('paper-noise-free').with_simulation(duration=0.2)
>>> with tempfile.TemporaryDirectory() as d:
...     r = run_simulation(s, d, figures=False)
...     sorted(p.name for p in r.files.values())
['summary.json', 'trace.npz']
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from ..design.outdir import prepare_output_dir
from ..design.scenario import Scenario
from .sim.errors import DivergenceError, IntegratorError
from .sim.simulation import simulate
from .sim.trace import Trace

__all__ = ["RunResult", "run_simulation", "write_json"]


def write_json(path: Path, data) -> Path:
    """Write ``data`` as indented JSON."""
    path.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n", encoding="utf-8")
    return path


@dataclass
class RunResult:
    """What :func:`run_simulation` wrote."""

    trace: Trace
    summary: dict
    files: dict[str, Path] = field(default_factory=dict)

    def report(self) -> str:
        """A few human-readable lines about the run."""
        s = self.summary
        ctrl = s.get("controller", "dsc")
        if s.get("adaptation", "sigma") != "sigma":
            ctrl += f", {s['adaptation']} adaptation"
        lines = [f"scenario {s.get('scenario')} ({ctrl}): {s.get('integrator')} dt = {s.get('dt')} s, "
                 f"{s.get('duration')} s simulated in {s.get('run_seconds', 0):.3f} s "
                 f"({'compiled C' if s.get('native') else 'CasADi VM'}"
                 + (f", controller from {Path(s['controller_lib']).name}"
                    if s.get("controller_lib") else "")
                 + (f", {s['discretization']} sampled-data controller"
                    if s.get("discretization", "continuous") != "continuous" else "") + ")"]
        for name in ("S11", "S12", "Sbar13"):
            v = s[name]
            if v["rms"] is not None:
                lines.append(f"  {name:7s} after {s['t_settle']:g} s: rms {v['rms']:.4g}, "
                             f"max |.| {v['max_abs']:.4g}")
        lines.append(f"  max |u| = {s['max_abs_u']:.4g} V at t = {s['t_max_abs_u']:.4g} s, "
                     f"max |i_a| = {s['max_abs_ia']:.4g} A at t = {s['t_max_abs_ia']:.4g} s")
        if s.get("max_abs_u_late") is not None:
            lines.append(f"  after {s['t_settle']:g} s: max |u| = {s['max_abs_u_late']:.4g} V at "
                         f"t = {s['t_max_abs_u_late']:.4g} s, max |i_a| = "
                         f"{s['max_abs_ia_late']:.4g} A at t = {s['t_max_abs_ia_late']:.4g} s")
        lines.append("  final ahat = " + ", ".join(f"{a:.4g}" for a in s["final_ahat"]))
        if s.get("sample_time") is not None:
            sensors = s.get("sensors") or {}
            shown = ([f"{k} {v}" for k, v in sensors.items() if v not in (None, 0, 0.0, False)]
                     if isinstance(sensors, dict) else [str(sensors)])
            lines.append(f"  sampled-data controller: T_s = {s['sample_time']:g} s "
                         f"({s.get('step_discretization', 'rk4')} step); sensors: "
                         + (", ".join(shown) or "ideal")
                         + (", one-sample delay" if s.get("delay") else ""))
        for name, act in (s.get("limits") or {}).items():
            if isinstance(act, dict) and "limit" in act:
                unit = "V" if name.startswith("u") else "A"
                lines.append(f"  {name} at its limit ±{act['limit']:g} {unit}: "
                             f"{act['time']:.4g} s ({100 * act['fraction']:.3g} % of the samples, "
                             f"{act.get('intervals', 0)} intervals)")
        lines += [f"  note: {n}" for n in s.get("notes") or ()]
        lines += [f"  wrote {p}" for p in self.files.values()]
        return "\n".join(lines)


def run_simulation(scenario: Scenario, out: str | Path, *, progress: bool = False,
                   figures: bool = True, other: Trace | None = None,
                   other_label: str | None = None, controller_lib=None) -> RunResult:
    """Simulate ``scenario`` and write ``trace.npz``, ``summary.json`` (and the figures) to ``out``.

    The figures (``fig2.png``, ``fig3.png``) carry the paper's digitized curves
    only when :func:`~dsclab.verify.studies.paper_data.compares_with_paper`
    holds for ``scenario``.

    A diverged run writes ``trace_partial.npz`` (finite samples only) and a
    summary with the divergence, then re-raises :class:`DivergenceError`; a run
    whose integrator failed does the same with :class:`IntegratorError` (the
    summary's ``integrator_failed`` says when, the step and the solver's message).  ``out`` is
    claimed before the simulation starts (an unusable one raises
    :class:`~dsclab.design.errors.OutputError`); files of an earlier run there are
    overwritten.
    """
    out = prepare_output_dir(out)
    try:
        trace = simulate(scenario, progress=progress, controller_lib=controller_lib)
    except (DivergenceError, IntegratorError) as exc:
        if exc.partial is not None and exc.partial.n > 0:
            exc.partial.save(out / "trace_partial.npz")
        event = ({"diverged": {"time": exc.time, "signal": exc.signal, "value": exc.value,
                               "message": str(exc)}}
                 if isinstance(exc, DivergenceError) else
                 {"integrator_failed": {"integrator": exc.integrator, "time": exc.time,
                                        "step": exc.step, "message": exc.solver_message,
                                        "error": str(exc)}})
        write_json(out / "summary.json", {"scenario": scenario.name, **event})
        raise
    summary = trace.summary()
    files = {"trace": trace.save(out / "trace.npz"),
             "summary": write_json(out / "summary.json", summary)}
    if figures:
        from .report.drive_figure import drive_figure
        from .report.figures import save_figures
        # the paper's digitized curves only when the scenario tracks the paper's reference
        files.update(save_figures(trace, out, scenario=scenario, other=other,
                                  other_label=other_label))
        files["drive"] = out / "drive.png"
        drive_figure(trace, u_max=scenario.actuator.u_max, i_max=scenario.actuator.i_max,
                     t_settle=summary.get("t_settle", 20.0), path=files["drive"])
    return RunResult(trace, summary, files)
