"""README blocks of issue 17 (your path, your motors, your controller rate), from ``dsclab paper``.

Each renderer reads the JSON that a step of :mod:`dsclab.verify.paper_realism`
wrote; :data:`README_FIGURES` lists the figures of those steps that the README
shows, copied next to it by :func:`copy_figures` when the README is rewritten.

Examples
--------
>>> README_FIGURES["docs/readme/figure8-fig2.png"]
'examples/figure8/fig2.png'
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from ..design.usertext import md_text

__all__ = ["examples_block", "sample_rate_block", "antiwindup_block", "README_FIGURES",
           "copy_figures"]

#: README figure (path relative to the README) → the ``dsclab paper`` output it is a copy of.
README_FIGURES = {
    "docs/readme/figure8-fig2.png": "examples/figure8/fig2.png",
    "docs/readme/figure8-drive.png": "examples/figure8/drive.png",
    "docs/readme/waypoints-fig2.png": "examples/waypoints/fig2.png",
    "docs/readme/sample_rate.png": "sample-rate/sample_rate.png",
    "docs/readme/antiwindup.png": "antiwindup/antiwindup.png",
}


def _load(out: Path, name: str) -> dict:
    from .readme import ReadmeError
    path = Path(out) / name
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ReadmeError(f"{path}: cannot read ({exc.strerror}); run dsclab paper --out "
                          f"{out} first") from None
    except json.JSONDecodeError as exc:
        raise ReadmeError(f"{path}: not JSON ({exc.msg}, line {exc.lineno})") from None


def _g(x, digits: int = 3) -> str:
    from .readme import _g as g
    return "—" if x is None else g(x, digits)


def examples_block(out: Path) -> str:
    """The path examples' tracking errors after the transient (``examples/examples.json``).

    Examples
    --------
    >>> import tempfile, json, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp()); (d / "examples").mkdir()
    >>> row = {"scenario": "figure8", "reference": "lemniscate", "t_settle": 20.0,
    ...        "rms_position": 0.0123, "max_position": 0.02, "rms_S11": 0.01, "rms_S12": 0.002,
    ...        "rms_Sbar13": 0.03, "max_abs_u": 26.3, "max_abs_u_late": 3.1, "diverged": None}
    >>> _ = (d / "examples" / "examples.json").write_text(json.dumps({"examples": [row]}))
    >>> print(examples_block(d).splitlines()[4])
    | figure8 | lemniscate | 0.0123 | 0.02 | 0.01 | 0.002 | 0.03 | 26.3 | 3.1 |
    """
    rows = _load(out, "examples/examples.json")["examples"]
    t_settle = next((r["t_settle"] for r in rows if r.get("t_settle") is not None), 20.0)
    lines = ["| scenario | reference | rms position error (m) | max position error (m) | "
             "rms S11 (m) | rms S12 (m) | rms S̄13 (rad) | max \\|u\\| (V) | "
             "max \\|u\\| after T0 (V) |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        name = md_text(str(r["scenario"]))     # user text: escaped for Markdown
        if r.get("diverged"):
            d = r["diverged"]
            lines.append(f"| {name} | {r['reference']} | diverged at t = {_g(d['time'], 4)} s "
                         f"({d.get('signal')}) | | | | | | |")
            continue
        lines.append(f"| {name} | {r['reference']} | {_g(r['rms_position'])} | "
                     f"{_g(r['max_position'])} | {_g(r['rms_S11'])} | {_g(r['rms_S12'])} | "
                     f"{_g(r['rms_Sbar13'])} | {_g(r['max_abs_u'])} | "
                     f"{_g(r['max_abs_u_late'])} |")
    return (f"Errors over t ≥ T0 = {_g(t_settle)} s (after the transient), with the paper's "
            "robot, gains and disturbance; the position error is ‖(x − x_r, y − y_r)‖.\n\n"
            + "\n".join(lines)
            + "\n\n![figure8: Fig. 2 layout](docs/readme/figure8-fig2.png)\n"
              "![figure8: the drives](docs/readme/figure8-drive.png)\n"
              "![waypoints: Fig. 2 layout](docs/readme/waypoints-fig2.png)")


def sample_rate_block(out: Path) -> str:
    """``dsclab sample-rate`` on the job's scenario (``sample-rate/sample_rate.json``).

    Examples
    --------
    >>> import tempfile, json, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp()); (d / "sample-rate").mkdir()
    >>> data = {"scenario": "paper", "statement": "slowest rate: T_s = 0.019 s", "candidates": [
    ...     {"sample_time": 0.001, "rms_position": 0.0615, "ratio": 1.0, "passed": True,
    ...      "stage": "grid", "diverged": None},
    ...     {"sample_time": 0.02, "rms_position": None, "ratio": None, "passed": False,
    ...      "stage": "bisection", "diverged": {"time": 0.1, "signal": "u[0] (u1)"}}]}
    >>> _ = (d / "sample-rate" / "sample_rate.json").write_text(json.dumps(data))
    >>> print(sample_rate_block(d).splitlines()[-1])
    | 0.02 | 50 | — | — | bisection | diverged at t = 0.1 s (u[0] (u1)) |
    """
    data = _load(out, "sample-rate/sample_rate.json")
    lines = [f"dsclab sample-rate --scenario {md_text(str(data['scenario']))}: "
             f"{data['statement']}.", "",
             "![sample rate](docs/readme/sample_rate.png)", "",
             "| T_s (s) | rate (Hz) | rms position error (m) | ratio | stage | verdict |",
             "|---|---|---|---|---|---|"]
    for c in data["candidates"]:
        if c.get("diverged"):
            d = c["diverged"]
            verdict = f"diverged at t = {_g(d['time'], 4)} s ({d.get('signal')})"
        else:
            verdict = "pass" if c["passed"] else "fail"
        rate = 1.0 / c["sample_time"]
        lines.append(f"| {_g(c['sample_time'], 4)} | {_g(rate, 4)} | {_g(c['rms_position'], 4)} "
                     f"| {_g(c['ratio'], 4)} | {c['stage']} | {verdict} |")
    return "\n".join(lines)


def antiwindup_block(out: Path) -> str:
    """The anti-windup study (``antiwindup/antiwindup.json``): one row per variant, its notes.

    Examples
    --------
    >>> import tempfile, json, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp()); (d / "antiwindup").mkdir()
    >>> v = {"name": "u_max 12 V", "u_max": 12.0, "freeze_adaptation": False, "rms": {
    ...      "position": 0.0614, "S11": 0.0392, "S12": 0.0472, "Sbar13": 0.0318},
    ...      "sat_fraction": 0.0006, "time_at_limit": 0.036, "peak_ahat": [12.3, 4.06, 0.0333,
    ...      3.49e-06], "max_u": 12.0, "diverged": None}
    >>> data = {"after": 20.0, "variants": [v], "notes": ["u_max 12 V: ..."]}
    >>> _ = (d / "antiwindup" / "antiwindup.json").write_text(json.dumps(data))
    >>> print(antiwindup_block(d).splitlines()[4])
    | 12 | running | 0.0614 | 0.0392 | 0.0472 | 0.0318 | 0.036 | 0.0006 | 12 | 12.3, 4.06, 0.0333, 3.49·10^−6 |
    """
    data = _load(out, "antiwindup/antiwindup.json")
    lines = [f"rms over t ≥ {_g(data['after'])} s; \"time at the limit\": either wheel at "
             "±u_max.", "",
             "| u_max (V) | adaptation while clamped | rms position error (m) | rms S11 (m) | "
             "rms S12 (m) | rms S̄13 (rad) | time at the limit (s) | share of samples | "
             "max \\|u\\| (V) | peak \\|â1\\|..\\|â4\\| |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for v in data["variants"]:
        u = "none" if v["u_max"] is None else _g(v["u_max"])
        mode = "—" if v["u_max"] is None else ("frozen" if v["freeze_adaptation"] else "running")
        if v.get("diverged"):
            d = v["diverged"]
            lines.append(f"| {u} | {mode} | diverged at t = {_g(d['time'], 4)} s "
                         f"({d.get('signal')}) | | | | | | | |")
            continue
        r = v["rms"]
        lines.append(f"| {u} | {mode} | {_g(r['position'])} | {_g(r['S11'])} | "
                     f"{_g(r['S12'])} | {_g(r['Sbar13'])} | {_g(v['time_at_limit'])} | "
                     f"{_g(v['sat_fraction'])} | {_g(v['max_u'])} | "
                     + ", ".join(_g(a) for a in v["peak_ahat"]) + " |")
    lines += ["", *(f"- {n}" for n in data.get("notes", [])), "",
              "![anti-windup](docs/readme/antiwindup.png)"]
    return "\n".join(lines)


def copy_figures(paper: str | Path, readme: str | Path) -> list[str]:
    """Copy :data:`README_FIGURES` from the ``dsclab paper`` folder next to the README.

    Returns the README-relative paths written; a missing source is skipped.
    """
    root, written = Path(readme).parent, []
    for dst, src in README_FIGURES.items():
        source = Path(paper) / src
        if source.is_file():
            target = root / dst
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, target)
            written.append(dst)
    return written
