"""The README's numbers, generated from the outputs of ``dsclab paper``.

README.md quotes what dsclab prints: the tracking errors of the paper run, the
Remark 3 complexity table, the poles of ``dsclab analyze``, the Remark 5
verdicts, the sensitivities, the Remark 6 comparison, the time of each step.
Those passages sit between markers, one block per subject::

    <!-- generated: complexity -->
    | | DSC | backstepping | ratio |
    ...
    <!-- end: complexity -->

and each block is rendered from the JSON files of a ``dsclab paper`` output
folder (the Monte Carlo block: of a ``dsclab montecarlo --n 200 --spread 20%``
folder) by the function registered for it in :data:`BLOCKS`.  Nothing in a
block is typed by hand: ``python -m dsclab.verify.cli.readme --from DIR
--montecarlo MCDIR`` rewrites every block of README.md, ``--check`` lists the
blocks that differ.  Blocks that report wall times (:attr:`Block.timing`) name the
machine and the date they were measured on (from ``DIR/paper.json``); the test
suite compares every other block with one rendered from a fresh run.

Examples
--------
>>> text = "intro\\n<!-- generated: demo -->\\nold\\n<!-- end: demo -->\\nrest\\n"
>>> print(replace_blocks(text, {"demo": "new line"}), end="")
intro
<!-- generated: demo -->
new line
<!-- end: demo -->
rest
>>> sorted(find_blocks(text))
['demo']
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from ..design.params import paper_name as _label
from .readme_realism import antiwindup_block, copy_figures, examples_block, sample_rate_block

__all__ = ["Block", "BLOCKS", "ReadmeError", "find_blocks", "replace_blocks", "render",
           "stale_blocks", "update_readme"]

_BLOCK = re.compile(r"<!-- generated: (?P<name>[a-z0-9-]+) -->\n(?P<body>.*?)"
                    r"<!-- end: (?P=name) -->", re.S)


class ReadmeError(ValueError):
    """A README or an output folder the generator cannot use (one line, names the file)."""


@dataclass(frozen=True)
class Block:
    """A generated block: its renderer and whether it reports wall times.

    Attributes
    ----------
    render : callable
        ``render(out: Path) -> str``: the block's text from a ``dsclab paper`` folder.
    timing : bool
        The block reports wall times (it names the machine and the date; the
        tests do not compare it with a fresh run).
    source : str
        The output folder it is rendered from: ``"paper"`` (``dsclab paper --out
        DIR``) or ``"montecarlo"`` (``dsclab montecarlo --out DIR``, N = 200, 20 %).
    """

    render: Callable[[Path], str]
    timing: bool = False
    source: str = "paper"


def _load(out: Path, name: str) -> dict:
    path = Path(out) / name
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ReadmeError(f"{path}: not found (expected the output folder of dsclab paper)") \
            from None
    except (OSError, ValueError) as exc:
        raise ReadmeError(f"{path}: not readable JSON ({exc})") from None


def _g(x: float, digits: int = 3) -> str:
    """``x`` to ``digits`` significant digits, with a real minus sign and thin grouping."""
    if x is None or not math.isfinite(x):
        return "—"
    s = f"{x:.{digits}g}"
    if "e" in s and 1 <= abs(x) < 1e6:     # 3217, not 3.22·10^3
        s = f"{x:.0f}"
    if "e" in s:
        m, e = s.split("e")
        s = f"{m}·10^{int(e)}"
    elif abs(x) >= 10000:
        s = f"{round(x):,}".replace(",", " ")
    return s.replace("-", "−")


def _measured(out: Path) -> str:
    """'measured on <processor>, <n> cores, <date>' from ``paper.json``."""
    meta = _load(out, "paper.json")
    m = meta["machine"]
    return (f"measured {meta['date']} on {m['processor']} ({m['cores']} cores, "
            f"{m['system']}, Python {m['python']})")


# --------------------------------------------------------------------------- blocks

def _tracking(out: Path) -> str:
    rows = ["| run | rms S11 (m) | rms S12 (m) | rms S̄13 (rad) | max \\|u\\| (V), at t (s) | "
            "max \\|u\\| after T0 (V), at t (s) | final â |", "|---|---|---|---|---|---|---|"]
    names = {"noise": "DSC, τ_d ~ N(0, 0.5) (the paper's run)", "noise-free": "DSC, τ_d = 0",
             "backstepping": "backstepping, τ_d ~ N(0, 0.5)"}
    t_settle = None
    for key, label in names.items():
        s = _load(out, f"{key}/summary.json")
        t_settle = s["t_settle"]
        late = ("—" if s.get("max_abs_u_late") is None else
                f"{_g(s['max_abs_u_late'])}, {_g(s['t_max_abs_u_late'], 4)}")
        rows.append(f"| {label} | {_g(s['S11']['rms'])} | {_g(s['S12']['rms'])} | "
                    f"{_g(s['Sbar13']['rms'])} | {_g(s['max_abs_u'], 4)}, "
                    f"{_g(s['t_max_abs_u'])} | {late} | "
                    + ", ".join(_g(a) for a in s["final_ahat"]) + " |")
    return (f"rms after T0 = {_g(t_settle)} s; max |u| over the whole run (the spike at the "
            f"start) and after T0.\n\n" + "\n".join(rows))


def _complexity(out: Path) -> str:
    rows = {(r["controller"], r["level"]): r for r in _load(out, "complexity.json")["rows"]}
    top = max(level for _, level in rows)
    d, b = rows[("dsc", top)], rows[("backstepping", top)]
    lines = ["| | DSC | backstepping | ratio |", "|---|---|---|---|"]
    for key, label in (("output_ops", "count_ops of u written in the inputs"),
                       ("output_ops_cse", "count_ops of u after cse"),
                       ("n_instructions", "CasADi instructions per call"),
                       ("c_lines", "lines of generated C")):
        lines.append(f"| {label} | {_g(d[key], 6)} | {_g(b[key], 6)} | "
                     f"{_g(b[key] / d[key], 3)} |")
    mid = rows.get(("dsc", 2)), rows.get(("backstepping", 2))
    tail = ""
    if all(mid):
        tail = (f"\n\nAt level 2 (+ robot dynamics, output x̄3) backstepping is "
                f"{_g(mid[1]['output_ops'] / mid[0]['output_ops'], 2)}× larger before cse.")
    return "\n".join(lines) + tail


def _complexity_timing(out: Path) -> str:
    rows = {(r["controller"], r["level"]): r for r in _load(out, "complexity.json")["rows"]}
    top = max(level for _, level in rows)
    d, b = rows[("dsc", top)]["ns_per_call"], rows[("backstepping", top)]["ns_per_call"]
    if d is None or b is None:
        return "Time per call was not measured in this run."
    return (f"Compiled with -O2, one call of u takes {_g(d)} ns (DSC) and {_g(b)} ns "
            f"(backstepping), {_g(b / d, 2)}× ({_measured(out)}).")


def _sensitivity(out: Path) -> str:
    d = _load(out, "sensitivity_local.json")
    params, metrics, norm = d["parameters"], d["metrics"], d["normalized"]
    row = norm[metrics.index("rms_S11")]
    top = sorted(range(len(params)), key=lambda j: -abs(row[j]))[:3]
    tracking = [norm[metrics.index(m)] for m in ("rms_S11", "rms_S12", "rms_Sbar13")]
    small = [p for j, p in enumerate(params)
             if max(abs(r[j]) for r in tracking) < 0.01]
    return ("On the paper run, rms S11 is most sensitive to "
            + ", ".join(f"{_label(params[j])} ({_g(row[j])})" for j in top)
            + ". " + (", ".join(map(_label, small)) if small else "No gain")
            + " hardly matter (|∂ln J/∂ln p| < 0.01 on rms S11, S12 and S̄13).")


def _adaptation(out: Path) -> str:
    d = _load(out, "adaptation.json")
    res = d["results"]
    label = {"sigma": "σ", "e-mod": "e-mod", "projection": "projection"}
    parts = [f"{_g(res[k]['last']['S11']['rms'], 2)} m ({label[k]})" for k in res]
    return (f"S11 rms over the last {_g(d['window'])} s of {_g(d['duration'])} s is "
            + ", ".join(parts[:-1]) + " and " + parts[-1] + ".")


def _pole_list(half: dict) -> str:
    """Poles of one analysis, conjugate pairs merged: '−146, …, −31.2 ± 54.2j (ζ 0.5), …'."""
    parts = []
    for (re_, im), zeta in zip(half["poles"], half["damping"]):
        if im < -1e-9 * max(1.0, abs(re_)):
            continue                         # the conjugate of a pole already listed
        if abs(im) <= 1e-9 * max(1.0, abs(re_)):
            parts.append(_g(re_))
        else:
            parts.append(f"{_g(re_)} ± {_g(im)}j (ζ {_g(zeta, 2)})")
    return ", ".join(parts)


def _analysis(out: Path) -> str:
    d = _load(out, "analysis.json")
    lines = []
    r, sg = d.get("reached"), d.get("sigma_equilibrium")
    if r is not None:
        lines.append(
            f"- **reached point** (the default), t = {_g(r['time'])} s of the paper's run "
            f"(straight line since t = {_g(r['straight_since'])} s): â = "
            + ", ".join(_g(a, 4) for a in r["ahat"]) + f", v_r = {_g(r['v_r'])} m/s, "
            f"estimates frozen: {_pole_list(r)}; bandwidth v_r → speed "
            f"{_g(r['bandwidth']['speed'])} rad/s, ω_r → turn rate "
            f"{_g(r['bandwidth']['turn'])} rad/s;")
    if sg is not None:
        lines.append(
            "- **σ-modification equilibrium** (`--point sigma-equilibrium`), â = "
            + ", ".join(_g(a, 4) for a in sg["ahat"]) + f", v_r = {_g(sg['v_r'])} m/s, "
            f"estimates as states: {_pole_list(sg)}; bandwidth v_r → speed "
            f"{_g(sg['bandwidth']['speed'])} rad/s.")
    for half, why in d.get("errors", {}).items():
        lines.append(f"- {half}: not available ({why})")
    return "\n".join(lines)


def _remark5(out: Path) -> str:
    d = _load(out, "remark5.json")
    c, runs = d["counts"], d["runs"]
    head = (", ".join(f"{n} {k}" for k, n in c.items()) + f" ({sum(runs.values())} runs: "
            + ", ".join(f"{n} {k.replace('_', ' ')}" for k, n in runs.items())
            + f"; swept on seed {d['seeds'][0]}, the stated errors are means ± sd over "
              f"{len(d['seeds'])} disturbance seeds; a run fails "
              f"when it diverges or max |u| > {_g(d['u_limit'])} V). Verdicts contradicted by "
              f"their own data: {len(d['contradictions'])}.")
    lines = ["| gain | Remark 5 | verdict | up to (bracket) | smallest error (at) | error at "
             "the paper's value |", "|---|---|---|---|---|---|"]
    for p in d["pieces"]:
        arrow = "↑" if p["direction"] == "increase" else "↓"
        lim = p.get("limit_at")
        upto = "—"
        if p["verdict"] in ("holds up to", "no effect") and p.get("failure") and lim:
            lo, hi = lim["bracket"]
            upto = f"{_g(lim['value'])} ({_g(lo)}–{_g(hi)}), then {p['failure']}"
        best = p.get("best")
        smallest = "—" if not best else (f"{_g(best['error'])} ± {_g(best['sd'], 1)} m "
                                         f"({_g(best['value'])})")
        at_nominal = [q for q in p["points"] if math.isclose(q["value"], p["nominal"],
                                                              rel_tol=1e-12)]
        nominal = (f"{_g(at_nominal[0]['error'])} m ({_g(p['nominal'])})" if at_nominal
                   and at_nominal[0]["error"] is not None else "—")
        lines.append(f"| {_label(p['parameter'])} | {arrow} | {p['verdict']} | {upto} | "
                     f"{smallest} | {nominal} |")
    return head + "\n\n" + "\n".join(lines)


def _comparison(out: Path) -> str:
    data = _load(out, "comparison.json").get("noise")
    if data is None:
        return "The scenario does not track the paper's reference: nothing was compared."
    lines = ["| panel | rms difference | reading uncertainty | ratio | flag |",
             "|---|---|---|---|---|"]
    for panel, p in data["panels"].items():
        flag = ""
        if p["flagged"]:
            flag = "**> 3×**" + (f" {p['direction']}" if p.get("direction") else "")
        lines.append(f"| {panel} | {_g(p['rms_diff'], 2)} | {_g(p['uncertainty'], 2)} | "
                     f"{_g(p['ratio'], 2)} | {flag} |")
    return "\n".join(lines) + "\n\n" + data["summary"]


def _montecarlo(mc: Path) -> str:
    d = _load(mc, "montecarlo.json")
    stats, nominal = d["statistics"], d["nominal"]
    drivers = ", ".join(f"{x['parameter']} ({_g(x['spearman'], 2)})" for x in d["drivers"])
    text = (f"At N = {d['n']} and {_g(100 * d['spread'])} %, {_g(100 * d['fraction_in_band'])} % "
            f"of runs stay within {_g(d['band'])} m after {_g(d['t0'])} s and "
            f"{'none' if d['diverged'] == 0 else d['diverged']} diverge"
            f"{'s' if d['diverged'] <= 1 else ''}. The rms position error is most "
            f"rank-correlated with {drivers} (Spearman).")
    late = stats.get("max_u_late")
    if late is not None:
        text += (f" The peak voltage after {_g(d['t0'])} s is {_g(nominal['max_u_late'])} V on "
                 f"the nominal robot and {_g(late['p5'])}–{_g(late['p95'])} V (p5–p95) over "
                 f"the runs")
        const = d.get("constant", {}).get("max_u")
        text += (f"; the whole-run max |u| is {_g(const['value'], 4)} V in every run (the "
                 f"t = {_g(const['time'])} s spike)." if const else ".")
    return text


def _guarantee(out: Path) -> str:
    d = _load(out, "guarantee.json")
    entries = d["zeta_entries"]
    binding = min(entries, key=lambda k: entries[k])
    lv = d.get("level") or {}
    ps = []
    for key in ("p1", "p2"):
        p = lv.get(key) or {}
        if p.get("unbounded"):
            ps.append(f"{key} = ∞")
        elif p.get("value") is not None:
            ps.append(f"{key} ≥ {_g(p['value'])}")
    line = d["verdict_line"].rstrip()
    text = (f"{line}{'' if line.endswith('.') else '.'} In numbers: ζ < {_g(d['zeta_max'])} "
            f"(binding: {binding}), ε ≥ {_g(d['epsilon_min'])}, V(0) = {_g(d['V0'])} against "
            f"μ* = {_g(d['mu_star'])}, v_r between {_g(d['v_r_min'])} and {_g(d['v_r_max'])} m/s")
    if ps and lv.get("mu") is not None:
        text += (f"; at μ = {_g(lv['mu'])} IPOPT finds " + " and ".join(ps)
                 + f" ({lv['p1'].get('starts', '?')} starts each)")
    run = d.get("run")
    if run:
        text += (f". Along the noisy run, V̇ ≤ −2ζ(V − V_p) + ε with the most favourable "
                 f"constants has its worst margin {_g(run['worst'])} at t = {_g(run['t_worst'])} s "
                 f"({'holds at every sample' if run['holds'] else 'violated at some samples'}: "
                 f"{d['run_verdict']})")
    cons = d.get("conservatism")
    text += (f"; guaranteed / observed position error: {_g(cons)}." if cons is not None
             else "; there is no guaranteed bound to compare with the observed error.")
    return text


def _tune(out: Path) -> str:
    d = _load(out, Path("tune") / "tune.json")
    v, c = d["validation"], d["constraints"]
    st, tu = v["stated"], v["tuned"]
    text = (f"Re-simulated with the scenario's own seed {v['own_seed']} (not used for training, "
            f"seed{'s' if len(d['train_seeds']) > 1 else ''} "
            f"{', '.join(map(str, d['train_seeds']))}), the tuned gains give an rms position "
            f"error after {_g(d['t0'])} s of {_g(tu['rms_pos_own'])} m against "
            f"{_g(st['rms_pos_own'])} m with the paper's: **factor {_g(d['factor'])}**, with "
            f"max |u| {_g(tu['max_u_own'], 4)} V (bound {_g(c['u_max'], 4)} V, the paper run's "
            f"own peak)")
    if v["fresh_seeds"]:
        text += (f"; on {len(v['fresh_seeds'])} fresh seeds {_g(tu['rms_pos_mean'])} ± "
                 f"{_g(tu['rms_pos_std'], 2)} m (paper gains {_g(st['rms_pos_mean'])} m), max |u| "
                 f"at most {_g(tu['max_u_max'], 4)} V")
    bound = c.get("at_lower_bound", []) + c.get("at_upper_bound", [])
    n_starts = len(d["starts"])
    text += (f". {n_starts} start{'s' if n_starts > 1 else ''}, {len(d['history'])} points "
             "evaluated, "
             f"{d['runs']} runs and {d['gradients']} gradients"
             + (f"; on the box's edge: {', '.join(bound)}" if bound else "") + ".")
    if "sign_conditions" in d:
        broken = [c["condition"] for c in d["sign_conditions"] if not c["holds"]]
        text += (" Theorem 1's sign conditions of (39) at the tuned gains: "
                 + (f"**broken: {', '.join(broken)}** (the theorem says nothing about these "
                    "gains)." if broken else "all hold."))
    changed = [(k, d["gains_before"][k], d["gains_after"][k]) for k in d["vary"]]
    rows = ["| gain | paper | tuned | ratio |", "|---|---|---|---|"]
    rows += [f"| {_label(k)} | {_g(a)} | {_g(b)} | {_g(b / a)} |" for k, a, b in changed if a]
    return text + "\n\n" + "\n".join(rows)


def _fit(out: Path) -> str:
    d = _load(out, Path("fit") / "comparison.json")
    if "skipped" in d:
        return f"Not shown: {d['skipped']}."
    info = _load(out, Path("fit") / "inferred.json")
    best = info.get("best_hypothesis") or {}
    n, st, fi = d["compared"], d["stated"], d["fitted"]
    text = (f"`{d['fitted_scenario']}` ({d['label']}) beside `{d['stated_scenario']}`, both "
            f"re-simulated by `dsclab paper`: best hypothesis **{best.get('name')}** "
            f"({best.get('description', '')}), figure time offset "
            f"{_g(d['figure_time_offset'])} s. The mean over panels of (rms / reading "
            f"uncertainty)² goes from {_g(st['mean_square_ratio'])} to "
            f"{_g(fi['mean_square_ratio'])}: **reduction {_g(d['reduction'])}×**; within 3× "
            f"the reading uncertainty: {st['within_3x']} of {n} panels stated, "
            f"{fi['within_3x']} of {n} fitted.")
    rows = ["| panel | stated | fitted (inferred) |", "|---|---|---|"]
    rows += [f"| {panel} | {_g(p['stated'], 2)}× | {_g(p['fitted'], 2)}× |"
             for panel, p in d["panels"].items()]
    est = ["| constant | stated | inferred | 95 % interval |", "|---|---|---|---|"]
    for e in info.get("estimates", []):
        hw = e.get("half_width_95")
        interval = ("undetermined" if hw is None or not e.get("determined") else
                    f"{_g(e['value'] - hw)} … {_g(e['value'] + hw)}")
        unit = f" ({e['unit']})" if e.get("unit") else ""
        bound = " (at its bound)" if e.get("at_bound") else ""
        est.append(f"| {e.get('label') or e['name']}{unit} | {_g(e.get('stated'))} | "
                   f"{_g(e['value'])} | {interval}{bound} |")
    labels = {e.get("name"): e.get("label") or e.get("name") for e in info.get("estimates", [])}
    und = [str(labels.get(u, u)) for u in d.get("undetermined") or []]
    tail = ("Undetermined by the figures: " + ", ".join(und) + "." if und else
            "Every fitted constant is determined by the figures.")
    if info.get("converged") is False:
        tail += " The fit did not converge: this is the best point it found."
    sc = info.get("step_check") or {}
    if sc.get("msr_half") is not None:
        tail += (f" At half its step ({sc.get('integrator')}, {_g(sc.get('dt_half'))} s) the "
                 f"same constants give a mean square ratio of {_g(sc['msr_half'])} instead of "
                 f"{_g(sc.get('msr'))}: the fit "
                 + ("**rests on the integration error of its step**" if sc.get("step_sensitive")
                    else "does not depend on its step")
                 + f"; peak |u| {_g(sc.get('max_u_stated'))} V stated, "
                 f"{_g(sc.get('max_u_fitted'))} V fitted ({_g(sc.get('max_u_half'))} V at half "
                 "the step).")
    return "\n\n".join([text, "\n".join(rows), "\n".join(est), tail])


def _timings(out: Path) -> str:
    meta = _load(out, "paper.json")
    lines = ["| step | time (s) |", "|---|---|"]
    lines += [f"| {s['name']} | {s['seconds']:.1f} |" for s in meta["steps"]]
    jobs = meta.get("jobs", 1)
    if jobs > 1:  # the steps overlapped: their sum is not the job's time
        lines.append(f"| sum of the steps ({jobs} processes) | "
                     f"{meta.get('steps_seconds', meta['seconds']):.1f} |")
        lines.append(f"| **total (wall time)** | **{meta['seconds']:.1f}** |")
    else:
        lines.append(f"| **total** | **{meta['seconds']:.1f}** |")
    return f"`dsclab paper`, {_measured(out)}:\n\n" + "\n".join(lines)


#: Block name → how it is rendered from a ``dsclab paper`` folder.
BLOCKS: dict[str, Block] = {
    "tracking": Block(_tracking),
    "complexity": Block(_complexity),
    "complexity-timing": Block(_complexity_timing, timing=True),
    "comparison": Block(_comparison),
    "analysis": Block(_analysis),
    "remark5": Block(_remark5),
    "sensitivity": Block(_sensitivity),
    "adaptation": Block(_adaptation),
    "guarantee": Block(_guarantee),
    "tune": Block(_tune),
    "fit": Block(_fit),
    "examples": Block(examples_block),
    "antiwindup": Block(antiwindup_block),
    "sample-rate": Block(sample_rate_block),
    "paper-timing": Block(_timings, timing=True),
    "montecarlo": Block(_montecarlo, source="montecarlo"),
}


# --------------------------------------------------------------------------- the file

def find_blocks(text: str) -> dict[str, str]:
    """Name → current body of every generated block in ``text`` (README markdown).

    Raises
    ------
    ReadmeError
        A block that is opened twice, or a marker without its partner.
    """
    found: dict[str, str] = {}
    for m in _BLOCK.finditer(text):
        if m["name"] in found:
            raise ReadmeError(f"README: block {m['name']!r} appears twice")
        found[m["name"]] = m["body"].rstrip("\n")
    opened = set(re.findall(r"<!-- generated: ([a-z0-9-]+) -->", text))
    closed = set(re.findall(r"<!-- end: ([a-z0-9-]+) -->", text))
    broken = (opened | closed) - set(found)
    if broken:
        raise ReadmeError(f"README: unbalanced markers for block(s) {', '.join(sorted(broken))}")
    return found


def replace_blocks(text: str, bodies: dict[str, str]) -> str:
    """``text`` with the body of each block named in ``bodies`` replaced."""
    find_blocks(text)

    def sub(m: re.Match) -> str:
        name = m["name"]
        body = bodies.get(name, m["body"].rstrip("\n"))
        return f"<!-- generated: {name} -->\n{body.rstrip()}\n<!-- end: {name} -->"
    return _BLOCK.sub(sub, text)


def render(paper: str | Path, *, montecarlo: str | Path | None = None, names=None,
           timings: bool = True) -> dict[str, str]:
    """Render the blocks ``names`` (default: all of :data:`BLOCKS`) from output folders.

    ``paper`` is a ``dsclab paper`` folder, ``montecarlo`` a ``dsclab montecarlo``
    folder (blocks from it are left out when it is None); ``timings=False`` leaves
    out the blocks that report wall times.
    """
    sources = {"paper": Path(paper), "montecarlo": None if montecarlo is None else
               Path(montecarlo)}
    names = list(BLOCKS) if names is None else list(names)
    unknown = [n for n in names if n not in BLOCKS]
    if unknown:
        raise ReadmeError(f"unknown README block(s) {', '.join(unknown)}; "
                          f"expected some of {', '.join(BLOCKS)}")
    return {n: BLOCKS[n].render(sources[BLOCKS[n].source]) for n in names
            if (timings or not BLOCKS[n].timing) and sources[BLOCKS[n].source] is not None}


def stale_blocks(text: str, paper: str | Path, *, montecarlo: str | Path | None = None,
                 timings: bool = False) -> dict[str, tuple]:
    """Blocks of ``text`` that differ from their rendering: name → (README, fresh).

    A block of :data:`BLOCKS` that the README lacks is stale too (README body None).
    """
    have = find_blocks(text)
    fresh = render(paper, montecarlo=montecarlo, timings=timings)
    return {n: (have.get(n), body) for n, body in fresh.items()
            if have.get(n) != body.rstrip()}


def update_readme(path: str | Path, paper: str | Path, *,
                  montecarlo: str | Path | None = None) -> list[str]:
    """Rewrite the blocks of the README at ``path`` from the folders; returns the changed names.

    The figures the blocks show are copied from ``paper`` next to the README
    (:data:`~dsclab.verify.readme_realism.README_FIGURES`).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ReadmeError(f"{path}: cannot read ({exc.strerror})") from None
    missing = [n for n in BLOCKS if n not in find_blocks(text)]
    if missing:
        raise ReadmeError(f"{path}: no marker for block(s) {', '.join(missing)}")
    changed = list(stale_blocks(text, paper, montecarlo=montecarlo, timings=True))
    path.write_text(replace_blocks(text, render(paper, montecarlo=montecarlo)),
                    encoding="utf-8")
    copy_figures(paper, path)   # the figures the blocks show (docs/readme/*.png)
    return changed
