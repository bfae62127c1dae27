"""The steps of ``dsclab paper`` (:mod:`dsclab.verify.paper`): each reads and extends a :class:`PaperContext`.

Each step is one study of the main job; :data:`dsclab.verify.paper.PAPER_STEPS`
lists them in order, :data:`~dsclab.verify.paper.PAPER_DEPENDS` says what each
needs from the steps before it.

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> ctx = PaperContext(scenario=Scenario.paper(), out=Path("out"), progress=False)
>>> ctx.runs, ctx.check_records
({}, None)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..design.scenario import Scenario
from .run import RunResult, run_simulation, write_json

__all__ = ["PaperContext", "paper_sweep_step", "paper_remark5_step", "paper_report_step",
           "paper_guarantee_step", "paper_tune_step", "report_traces", "paper_fit_step",
           "fit_comparison", "fit_comparison_text", "FIT_LABEL"]


@dataclass
class PaperContext:
    """What the steps of the main job share."""

    scenario: Scenario
    out: Path
    progress: bool
    runs: dict[str, RunResult] = field(default_factory=dict)
    files: dict[str, Path] = field(default_factory=dict)
    lines: list[str] = field(default_factory=list)
    #: the check step's results as records (what the report shows), None before it ran
    check_records: list[dict] | None = None


def _step_simulate(ctx: PaperContext) -> None:
    base = ctx.scenario.with_controller(kind="dsc")
    runs = (("noise", base.with_noise(True)), ("noise-free", base.with_noise(False)),
            ("backstepping", base.with_noise(True).with_controller(kind="backstepping")))
    for key, scen in runs:
        ctx.runs[key] = run_simulation(scen, ctx.out / key, progress=ctx.progress, figures=False)
        ctx.files.update({f"{key}/{k}": v for k, v in ctx.runs[key].files.items()})
    from .report.figures import save_figures
    ctx.files.update(save_figures(ctx.runs["noise"].trace, ctx.out, scenario=ctx.scenario,
                                  other=ctx.runs["noise-free"].trace, other_label="noise-free",
                                  backstepping=ctx.runs["backstepping"].trace))
    for key, run in ctx.runs.items():
        s = run.summary
        if s["S11"]["rms"] is None:   # the run ends before t_settle: no tracking window
            errors = (f"no rms after {s['t_settle']:g} s (the run ends at "
                      f"{run.trace.t[-1]:g} s)")
        else:
            errors = (f"S11 rms {s['S11']['rms']:.4f} m, S12 rms {s['S12']['rms']:.4f} m, "
                      f"Sbar13 rms {s['Sbar13']['rms']:.4f} rad after {s['t_settle']:g} s")
        late = ("" if s.get("max_abs_u_late") is None else
                f" (after {s['t_settle']:g} s: {s['max_abs_u_late']:.2f} V at "
                f"t = {s['t_max_abs_u_late']:.2f} s)")
        ctx.lines.append(
            f"{key:10s}: {errors}; max |u| {s['max_abs_u']:.2f} V at t = "
            f"{s['t_max_abs_u']:.3g} s{late}; final ahat "
            + ", ".join(f"{a:.4g}" for a in s["final_ahat"])
            + f"  ({s.get('integrator', '?')}, {s['run_seconds']:.3f} s)")


def _step_compare(ctx: PaperContext) -> None:
    from .studies.paper_data import compare, compares_with_paper
    texts, data = [], {}
    if not compares_with_paper(ctx.scenario):
        # the digitized curves belong to another manoeuvre: distances to them mean nothing
        for key in ctx.runs:
            texts.append(f"# {key}: not compared: the scenario does not track the paper's "
                         "reference from the paper's initial state\n")
            data[key] = None
    for key, run in ctx.runs.items():
        if key in data:
            continue
        cmp = compare(run.trace, controller="backstepping" if key == "backstepping" else "dsc")
        data[key] = {"panels": cmp.to_dict(), "flagged": [r.panel for r in cmp.flagged()],
                     "summary": cmp.summary_line()}
        texts.append(f"# {key} run vs the paper's digitized curves\n{cmp.to_text()}\n")
    (ctx.out / "comparison.txt").write_text("\n".join(texts), encoding="utf-8")
    ctx.files["comparison.txt"] = ctx.out / "comparison.txt"
    ctx.files["comparison.json"] = write_json(ctx.out / "comparison.json", data)
    ctx.lines.append("")
    ctx.lines.append(texts[0].rstrip())


def _step_check(ctx: PaperContext) -> None:
    from .studies.check_cache import record_of_result
    from .studies.checks import run_checks
    report = run_checks()
    ctx.check_records = [record_of_result(r) for r in report.results]
    (ctx.out / "checks.txt").write_text(report.to_table() + "\n", encoding="utf-8")
    (ctx.out / "checks.json").write_text(report.to_json() + "\n", encoding="utf-8")
    ctx.files["checks.txt"] = ctx.out / "checks.txt"
    ctx.files["checks.json"] = ctx.out / "checks.json"
    ctx.lines.append("")
    ctx.lines.append("# the derivation, machine-checked (dsclab check)")
    ctx.lines.append(report.to_table().splitlines()[-1])
    for r in report.results:
        if r.verdict.value != "holds":
            ctx.lines.append(f"  {r.id:<15} {r.verdict.value:<12} "
                             + (r.condition or r.corrected or r.evidence)[:150])


def _step_complexity(ctx: PaperContext) -> None:
    from .studies.complexity import complexity
    table = complexity()
    ctx.files.update({k: v for k, v in table.write(ctx.out).items()})
    ctx.lines.append("")
    ctx.lines += table.to_text().splitlines()


def _step_analyze(ctx: PaperContext) -> None:
    from .studies.analyze import analyze_both
    from .studies.operating_point import disturbance_text
    # the reached point is read from the paper's run with its disturbance (DIR/noise), as in
    # the paper; the σ-equilibrium is found at the same v_r
    noisy = ctx.scenario.with_controller(kind="dsc").with_noise(True)
    pair = analyze_both(noisy, trace=ctx.runs["noise"].trace, out=ctx.out,
                        source="the paper's run noise/trace.npz, "
                               + disturbance_text(noisy.disturbance))
    ctx.files.update(pair.files)
    ctx.lines.append("")
    ctx.lines += pair.report().splitlines()


def _step_adaptation(ctx: PaperContext) -> None:
    from .studies.adaptation import adaptation_study
    study = adaptation_study(ctx.scenario, progress=ctx.progress, out=ctx.out)
    ctx.files.update(study.files)
    ctx.lines.append("")
    ctx.lines += study.report().splitlines()


def _skipped_unless_batchable(ctx: PaperContext, scenario: Scenario, what: str) -> bool:
    """Start the step's part of the summary; True (with a line saying why) when the batched
    runner cannot run ``scenario``."""
    ctx.lines.append("")
    if not scenario.batchable:
        ctx.lines.append(f"# {what} skipped: it needs simulation.integrator = 'rk4' or 'auto', "
                         "discretization = 'continuous' and no controller.sample_time")
        return True
    return False


def paper_sweep_step(ctx: PaperContext, *, points: int = 5, factor: float = 2.0) -> None:
    """The ``dsclab paper`` step: each gain alone over [value/factor, value·factor] (log).

    ``points`` values per gain (17 gains: 85 runs of the scenario's full horizon,
    a few seconds), into ``ctx.out / "sweep"``; adds ``sweep/results.csv``,
    ``sweep/meta.json``, ``sweep/plots/oat_overview.png`` and ``oat_panels.png`` to
    ``ctx.files`` and a summary to ``ctx.lines``.
    """
    from .studies.sweep import SweepSpec, plot_sweep, run_sweep
    scenario = ctx.scenario.with_controller(kind="dsc")
    if _skipped_unless_batchable(ctx, scenario, "gain sweep"):
        return
    vary = [f"{name}=log:{v / factor!r}:{v * factor!r}:{points}"
            for name, v in scenario.gains.to_dict().items()]
    spec = SweepSpec.parse(vary)
    result = run_sweep(scenario, spec, out=Path(ctx.out) / "sweep", force=True,
                       progress=ctx.progress, plots=False)
    plots = plot_sweep(spec, result.rows(), result.out / "plots", scenario=scenario,
                       detail=False)
    for p in (result.results, result.meta, *plots):
        ctx.files[p.relative_to(ctx.out).as_posix()] = p
    ctx.lines.append(f"# gain sweep: each gain alone from 1/{factor:g} to {factor:g} times its "
                     f"value ({points} points, log-spaced): {result.n_runs} runs in "
                     f"{result.seconds:.1f} s, {result.n_diverged} diverged")
    ctx.lines += result.summary_lines()


def _metric_options(ctx: PaperContext):
    """The studies' metric window, as the sweep's: after 20 s, or the second half of a shorter run."""
    from .studies.sweep import default_metric_options
    return default_metric_options(ctx.scenario)


def _step_sensitivity(ctx: PaperContext) -> None:
    from .studies.sensitivity import local_sensitivity
    local = local_sensitivity(ctx.scenario, options=_metric_options(ctx))
    ctx.files.update(local.save(ctx.out))
    ctx.lines.append("")
    ctx.lines += local.report().splitlines()


def paper_remark5_step(ctx: PaperContext, *, seeds: int = 3, refine: bool = True) -> None:
    """The ``dsclab paper`` step: run the study into ``ctx.out`` (a ``PaperContext``).

    Adds ``remark5.txt``, ``remark5.json``, ``remark5.png`` to ``ctx.files`` and
    the report to ``ctx.lines``.  ``seeds`` and ``refine`` go to
    :func:`~dsclab.verify.studies.remark5.remark5_study` (the main job replicates
    over 3 disturbance seeds and refines every located value to 5 %).
    """
    from .studies.remark5 import remark5_study
    study = remark5_study(ctx.scenario, out=ctx.out, progress=ctx.progress,
                          options=_metric_options(ctx), seeds=seeds, refine=refine)
    ctx.files.update(study.files)
    ctx.lines.append("")
    ctx.lines += [ln for ln in study.report().splitlines() if not ln.startswith("  wrote ")]


def paper_report_step(ctx: PaperContext) -> None:
    """The ``dsclab paper`` step: build the report into ``ctx.out`` (a ``PaperContext``).

    Adds ``derivation.ipynb`` and ``derivation.html`` to ``ctx.files`` and a
    line to ``ctx.lines``.
    """
    from .report.build import build_report
    result = build_report(ctx.scenario, ctx.out, progress=ctx.progress, force=True,
                          traces=report_traces(ctx),
                          checks=getattr(ctx, "check_records", None))
    ctx.files.update({p.name: p for p in result.files.values()})
    ctx.lines.append("")
    ctx.lines.append(f"# the derivation report ({result.seconds:.1f} s): "
                     + ", ".join(p.name for p in result.files.values()))


def report_traces(ctx: PaperContext) -> dict[str, Path]:
    """The runs of the simulate step that are exactly the report's own runs (``trace.npz``).

    The report simulates ``scenario`` with the DSC controller and with backstepping,
    with the scenario's own disturbance; the main job's ``noise`` (or ``noise-free``)
    and ``backstepping`` runs are those when the scenario's disturbance is on (off).
    """
    dsc = ctx.scenario.with_controller(kind="dsc")
    base = ctx.scenario.with_controller(kind="dsc")
    made = {"noise": base.with_noise(True), "noise-free": base.with_noise(False),
            "backstepping": base.with_noise(True).with_controller(kind="backstepping")}
    wanted = {"dsc": dsc, "backstepping": dsc.with_controller(kind="backstepping")}
    out = {}
    runs, files = getattr(ctx, "runs", {}), getattr(ctx, "files", {})
    for key, scen in wanted.items():
        for run_key, made_scen in made.items():
            trace_file = files.get(f"{run_key}/trace")
            if made_scen == scen and run_key in runs and trace_file is not None:
                out[key] = trace_file
                break
    return out


def paper_guarantee_step(ctx: PaperContext, *, starts: int = 4) -> None:
    """The ``dsclab paper`` step: Theorem 1 in numbers for the paper's run (``dsclab guarantee``).

    Checks the bound against the simulate step's run with the disturbance
    (``ctx.runs["noise"]``); ``starts`` IPOPT starts per p-maximization.  Adds
    ``guarantee.txt``, ``.json``, ``.png`` to ``ctx.files`` and the table to ``ctx.lines``.
    """
    from .studies.guarantee import guarantee
    noisy = ctx.scenario.with_controller(kind="dsc").with_noise(True)
    run = ctx.runs.get("noise")
    g = guarantee(noisy, trace=None if run is None else run.trace, starts=starts)
    ctx.files.update(g.save(ctx.out))
    ctx.lines.append("")
    ctx.lines += g.to_table().splitlines()


def paper_tune_step(ctx: PaperContext, *, starts: int = 1, max_iter: int = 20,
                    seeds: int = 1, validation_seeds: int = 2) -> None:
    """The ``dsclab paper`` step: one tuned design of all 17 gains (``dsclab tune --all``, bounded).

    ``starts`` start (the paper's gains), at most ``max_iter`` iterations, ``seeds``
    training seed (not the scenario's own), then the re-simulation with the
    scenario's seed and ``validation_seeds`` fresh ones; about 30 s on 2 cores
    (``dsclab tune --all`` with 3 starts and 2 seeds goes further in about 3 min).
    Writes ``tune/`` (tuned.toml, tune.txt, tune.json, convergence.png,
    before_after.png) and adds which of Theorem 1's sign conditions the tuned gains
    break.  Skipped (with a line) for a scenario the batched runner cannot run.
    """
    from ..design.params import Gains
    from .studies.tune import tune
    scenario = ctx.scenario.with_controller(kind="dsc")
    if _skipped_unless_batchable(ctx, scenario, "tuned design"):
        return
    result = tune(scenario, vary=Gains.names(), starts=starts, max_iter=max_iter, seeds=seeds,
                  validation_seeds=validation_seeds, progress=ctx.progress)
    for name, path in result.save(ctx.out / "tune").items():
        ctx.files[f"tune/{name}"] = path
    ctx.lines.append(f"# a tuned design (dsclab tune --all, {starts} start, <= {max_iter} "
                     f"iterations, {seeds} training seed)")
    ctx.lines += result.table().splitlines()
    broken = [c["condition"] for c in result.sign_conditions() if not c["holds"]]
    ctx.lines.append("Theorem 1's sign conditions (39) for the tuned gains: "
                     + ("all hold" if not broken else "broken: " + ", ".join(broken)
                        + " (the theorem says nothing about these gains)"))


# --- the fitted scenario beside the stated one (issue 15) --------------------------------

#: What the fit step calls the inferred scenario's run in its texts.
FIT_LABEL = "inferred by dsclab fit"


def fit_comparison(stated, fitted) -> dict:
    """Per panel the stated and the fitted run's rms / reading uncertainty, and their means.

    ``stated`` and ``fitted`` are :class:`~dsclab.verify.studies.paper_data.Comparison`
    objects of the same panels.  The mean over panels of ratio² is taken over the
    panels with at least one compared point (as ``dsclab fit`` does); ``reduction``
    is stated / fitted; ``within_3x`` counts the compared panels not flagged.

    Examples
    --------
    >>> from dsclab.verify.studies.paper_data import Comparison, PanelDiff
    >>> def cmp(*rms):
    ...     return Comparison(rows=[PanelDiff(p, 10, v, v, v, 1.0, 't', 1.0, 0.1)
    ...                             for p, v in zip(('u1', 'u2'), rms)])
    >>> d = fit_comparison(cmp(1.0, 0.2), cmp(0.1, 0.2))
    >>> d['panels']['u1'], d['stated']['mean_square_ratio'], d['fitted']['mean_square_ratio']
    ({'stated': 10.0, 'fitted': 1.0, 'uncertainty': 0.1, 'n_stated': 10, 'n_fitted': 10}, 52.0, 2.5)
    >>> d['reduction'], d['stated']['within_3x'], d['fitted']['within_3x'], d['compared']
    (20.8, 1, 2, 2)
    """
    import math

    def clean(v):
        return None if v is None or not math.isfinite(v) else float(v)

    panels = {}
    for row in stated.rows:
        other = fitted.row(row.panel)
        panels[row.panel] = {"stated": clean(row.ratio), "fitted": clean(other.ratio),
                             "uncertainty": clean(row.uncertainty), "n_stated": row.n,
                             "n_fitted": other.n}

    def figures(cmp) -> dict:
        rows = [r for r in cmp.rows if r.n > 0]
        msr = sum(r.ratio ** 2 for r in rows) / len(rows) if rows else math.nan
        return {"mean_square_ratio": clean(msr), "within_3x": sum(not r.flagged for r in rows)}

    a, b = figures(stated), figures(fitted)
    red = (a["mean_square_ratio"] / b["mean_square_ratio"]
           if a["mean_square_ratio"] is not None and b["mean_square_ratio"] else None)
    return {"panels": panels, "stated": a, "fitted": b,
            "reduction": None if red is None else round(red, 12),
            "compared": sum(1 for r in stated.rows if r.n > 0)}


def _times_text(v) -> str:
    return "-" if v is None else (f"{v:.2g}x" if v < 100 else f"{v:.0f}x")


def fit_comparison_text(data: dict, *, stated: str, fitted: str) -> list[str]:
    """The table of :func:`fit_comparison` (``data`` plus ``hypothesis``) as lines.

    Examples
    --------
    >>> d = {'panels': {'u1': {'stated': 10.0, 'fitted': 1.0}}, 'compared': 1, 'reduction': 100.0,
    ...      'stated': {'mean_square_ratio': 100.0, 'within_3x': 0},
    ...      'fitted': {'mean_square_ratio': 1.0, 'within_3x': 1}, 'hypothesis': 'rk4-1ms'}
    >>> print("\\n".join(fit_comparison_text(d, stated='paper', fitted='paper-fitted')))
    panel    paper  paper-fitted
    u1         10x            1x
    mean over panels of (rms / reading uncertainty)²: paper 100, paper-fitted 1 (reduction 100x)
    within 3x the reading uncertainty: paper 0 of 1 panels, paper-fitted 1 of 1
    """
    w = max(8, *(len(p) + 1 for p in data["panels"]))
    lines = [f"{'panel':<{w}}{stated:>6}  {fitted:>{max(6, len(fitted))}}"]
    for panel, p in data["panels"].items():
        lines.append(f"{panel:<{w}}{_times_text(p['stated']):>6}  "
                     f"{_times_text(p['fitted']):>{max(6, len(fitted))}}")
    a, b, n = data["stated"], data["fitted"], data["compared"]
    red = data["reduction"]
    lines.append(f"mean over panels of (rms / reading uncertainty)²: {stated} "
                 f"{a['mean_square_ratio']:.3g}, {fitted} {b['mean_square_ratio']:.3g} "
                 f"(reduction {'-' if red is None else f'{red:.3g}x'})")
    lines.append(f"within 3x the reading uncertainty: {stated} {a['within_3x']} of {n} panels, "
                 f"{fitted} {b['within_3x']} of {n}")
    return lines


def _fit_skip(ctx: PaperContext, title: str, why: str) -> None:
    out = ctx.out / "fit"
    out.mkdir(parents=True, exist_ok=True)
    (out / "comparison.txt").write_text(f"{title}: skipped: {why}\n", encoding="utf-8")
    ctx.files["fit/comparison.txt"] = out / "comparison.txt"
    ctx.files["fit/comparison.json"] = write_json(out / "comparison.json", {"skipped": why})
    ctx.lines.append(f"{title}: skipped: {why}")


def paper_fit_step(ctx: PaperContext) -> None:
    """The ``dsclab paper`` step: the shipped fitted scenario (``paper-fitted``) beside the stated.

    Simulates the scenario the shipped fit names (``fitted_scenario`` of
    :func:`~dsclab.verify.studies.fit.shipped.shipped_fit`, over the job's horizon
    when that is shorter; it does not re-run the fit) and compares it, like the
    simulate step's stated run with the disturbance (``ctx.runs["noise"]``), with
    the digitized curves.  Writes ``fit/comparison.txt``, ``fit/comparison.json``
    (:func:`fit_comparison` plus which runs and the hypothesis), ``fit/fit_fig2.png``,
    ``fit/fit_fig3.png``, ``fit/inferred.json`` (the shipped fit.json, rewritten) and
    ``fit/fitted/`` (the fitted run); adds lines that label the fitted run as
    inferred.  Skipped (with a line and a ``comparison.json`` saying why) when the
    job's scenario does not track the paper's reference from its initial state.
    """
    from .studies.fit import shipped
    from .studies.fit.figures import overlay_fig2, overlay_fig3
    from .studies.paper_data import compare, compares_with_paper
    title = "# the fitted scenario beside the stated one (paper-fitted, inferred by dsclab fit)"
    ctx.lines.append("")
    if not compares_with_paper(ctx.scenario):
        _fit_skip(ctx, title, "the scenario does not track the paper's reference from the "
                  "paper's initial state, so a fit to the paper's figures says nothing about it")
        return
    try:
        info = shipped.shipped_fit()
    except OSError:   # an installation without the shipped fit
        _fit_skip(ctx, title, "no shipped fit in this installation "
                  f"({shipped.SHIPPED_JSON.name} is missing)")
        return
    except ValueError as exc:
        _fit_skip(ctx, title, f"the shipped {shipped.SHIPPED_JSON.name} does not parse ({exc})")
        return
    fitted_scen = Scenario.load(info["fitted_scenario"])
    duration = ctx.scenario.simulation.duration
    if duration < fitted_scen.simulation.duration:
        fitted_scen = fitted_scen.with_simulation(duration=duration)
    out = ctx.out / "fit"
    stated_run = ctx.runs["noise"]
    fitted_run = run_simulation(fitted_scen, out / "fitted", progress=ctx.progress, figures=False)
    ctx.files.update({f"fit/fitted/{k}": v for k, v in fitted_run.files.items()})
    traces = (stated_run.trace, fitted_run.trace)
    data = fit_comparison(compare(stated_run.trace), compare(fitted_run.trace))
    best = info.get("best_hypothesis") or {}
    data.update({"stated_scenario": ctx.scenario.name, "stated_run": "noise",
                 "fitted_scenario": fitted_scen.name, "label": FIT_LABEL,
                 "hypothesis": best.get("name"),
                 "figure_time_offset": fitted_scen.figure_time_offset,
                 "duration": duration, "undetermined": list(info.get("undetermined", [])),
                 "fit_stated_reduction": (info.get("mean_square_ratio") or {}).get("reduction"),
                 "inferred": "inferred.json"})
    ctx.files["fit/inferred.json"] = write_json(out / "inferred.json", info)
    ctx.files["fit/comparison.json"] = write_json(out / "comparison.json", data)
    fitted_name = f"{fitted_scen.name} ({FIT_LABEL})"
    table = fit_comparison_text(data, stated=ctx.scenario.name, fitted=fitted_scen.name)
    labels = {e.get("name"): e.get("label") or e.get("name") for e in info.get("estimates", [])}
    undetermined = ", ".join(str(labels.get(u, u)) for u in data["undetermined"]) or "none"
    lines = [f"{title}", f"{fitted_name}: the constants the paper does not print, fitted to "
             f"its own figures under the hypothesis {best.get('name')!s} "
             f"({best.get('description', '')}); the stated-assumption run "
             f"({ctx.scenario.name}, noise/) stays the reproduction",
             *table, f"undetermined by the figures: {undetermined}"]
    if info.get("converged") is False:
        lines.append("the shipped fit did not converge: it is the best point dsclab fit found")
    sc = info.get("step_check") or {}
    if sc.get("step_sensitive"):
        lines.append(f"the shipped fit rests on the integration error of its step: at half the "
                     f"step ({sc.get('dt_half')} s) the same constants give a mean square "
                     f"ratio of {sc.get('msr_half'):.4g} instead of {sc.get('msr'):.4g}")
    if ctx.scenario.name == fitted_scen.name:
        lines.insert(1, f"(the job's scenario is {fitted_scen.name} itself: both columns are "
                        "inferred runs)")
    (out / "comparison.txt").write_text("\n".join(lines) + "\n", encoding="utf-8")
    ctx.files["fit/comparison.txt"] = out / "comparison.txt"
    ctx.files["fit/fit_fig2.png"] = overlay_fig2(traces, out / "fit_fig2.png")
    ctx.files["fit/fit_fig3.png"] = overlay_fig3(traces, out / "fit_fig3.png")
    ctx.lines += lines
