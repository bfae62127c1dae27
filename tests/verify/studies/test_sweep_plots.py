"""Sweep figures and summaries: constant metrics greyed and named, distinct curves, labels;
a results.csv of an older metric layout refused on resume."""

import json

import numpy as np
import pytest
from dsclab.design.scenario import Scenario
from dsclab.verify.sim.metrics import METRICS
from dsclab.verify.studies.sweep import SweepError, SweepSpec, run_sweep
from dsclab.verify.studies.sweep import plots as sweep_plots
from dsclab.verify.studies.sweep.plots import constant_panels, curve_styles
from dsclab.verify.studies.sweep.spec import KEY_METRICS
from dsclab.verify.studies.sweep.store import _sha256

GREY = (0.93, 0.93, 0.93, 1.0)


def _rows(max_u):
    return [{"varied": "k1", "k1": v, "diverged": 0.0, "rms_S11": 0.1 / v, "settle_time": v,
             "energy": 100.0 * v, "max_u": u, "t_max_u": 0.0, "max_u_late": 2.0 * v,
             "max_ia_late": 0.5 * v} for v, u in zip((1.0, 2.0, 4.0), max_u)]


def _texts(ax):
    return [t.get_text() for t in ax.texts]


@pytest.mark.parametrize("max_u,greyed", [((26.32, 26.32, 26.32), True),
                                          ((26.32, 26.32 * (1 + 1e-12), 26.32), True),
                                          ((26.32, 27.0, 26.32), False)])
def test_a_constant_metric_is_greyed_with_its_value(max_u, greyed):
    rows = _rows(max_u)
    spec = SweepSpec.parse("k1=1,2,4")
    fig = sweep_plots._oat_figure(spec.axes[0], rows, 2.0, "t")
    ax = fig.axes[KEY_METRICS.index("max_u")]
    assert (ax.get_facecolor() == GREY) is greyed
    assert any("constant: 26.32 V in every run (at t = 0 s)" in t for t in _texts(ax)) is greyed
    other = fig.axes[KEY_METRICS.index("max_u_late")]          # varies: drawn normally
    assert other.get_facecolor() != GREY and not _texts(other)
    assert ("max_u" in constant_panels(rows)) is greyed


def test_every_axis_of_the_sweep_figures_is_labelled_with_a_unit():
    rows = _rows((20.0, 21.0, 22.0))
    spec = SweepSpec.parse("k1=1,2,4")
    fig = sweep_plots._oat_figure(spec.axes[0], rows, 2.0, "t")
    for ax in fig.axes:
        assert ax.get_xlabel() == "k1 (SI)" and ax.get_ylabel().endswith(")")
        assert "(-)" not in ax.get_ylabel()


@pytest.mark.parametrize("n", [1, 3, 10, 11, 17, 20, 30])
def test_curve_styles_never_repeat(n):
    st = curve_styles(n)
    assert len(st) == n
    assert len({(s["color"], s["marker"], s["ls"]) for s in st}) == n
    assert len({s["color"] for s in st}) == min(n, 20)          # distinct colours while any are left


def test_the_overview_has_one_colour_per_parameter():
    names = ["k1", "k2", "k3", "k4", "k5", "gamma1", "gamma2", "gamma3", "gamma4", "sigma1",
             "sigma2", "sigma3"]
    spec = SweepSpec.parse([f"{n}=1,2" for n in names])
    s = Scenario.load("paper")
    rows = []
    for i, a in enumerate(spec.axes):
        base = a.base(s)
        for v in (1.0, 2.0):
            rows.append({"varied": a.name, **{b.name: b.base(s) for b in spec.axes},
                         a.name: v * base, "diverged": 0.0, "rms_S11": 0.1 * v + i,
                         "settle_time": v + i, "energy": v + i, "max_u": 26.32,
                         "t_max_u": 0.0, "max_u_late": v + i, "max_ia_late": v + i})
    fig = sweep_plots._overview_figure(spec, rows, s, "t")
    ax = fig.axes[0]
    colours = [tuple(line.get_color()) if not isinstance(line.get_color(), str)
               else line.get_color() for line in ax.get_lines() if line.get_label() in names]
    assert len(colours) == len(names) == len(set(colours))
    u = fig.axes[KEY_METRICS.index("max_u")]
    assert u.get_facecolor() == GREY and "constant: 26.32 V" in " ".join(_texts(u))


def test_summary_names_a_constant_metric_and_the_late_window(tmp_path):
    """On the paper's start k1 leaves the t = 0 spike of u where it is and k4 does not."""
    s = Scenario.load("paper-noise-free").with_simulation(duration=1.0)
    r = run_sweep(s, SweepSpec.parse(["k1=2,4", "k4=1,3"]), out=tmp_path, workers=1,
                  plots=False)
    lines = r.summary_lines()
    k1 = next(line for line in lines if line.strip().startswith("k1"))
    k4 = next(line for line in lines if line.strip().startswith("k4"))
    rows = r.rows()
    assert len({row["max_u"] for row in rows if row["varied"] == "k1"}) == 1   # the data ...
    assert len({row["max_u"] for row in rows if row["varied"] == "k4"}) == 2
    assert "max_u constant 26.32 V" in k1 and "max_u constant" not in k4      # ... and the text
    assert any("after T0 = 0.5 s" in line for line in lines)
    assert all(set(METRICS) <= set(row) for row in rows)


def test_resume_of_a_results_csv_with_the_old_metric_columns_is_one_clear_line(tmp_path):
    """As written before the late peaks existed: the 16 metric columns of that version."""
    s = Scenario.load("paper-noise-free").with_simulation(duration=1.0)
    spec = SweepSpec.parse("k1=2,4")
    r = run_sweep(s, spec, out=tmp_path, workers=1, plots=False)
    new = ("t_max_u", "max_u_late", "t_max_u_late", "t_max_ia", "max_ia_late", "t_max_ia_late")
    lines = r.results.read_text().splitlines()
    header = lines[0].split(",")
    keep = [i for i, c in enumerate(header) if c not in new]
    r.results.write_text("\n".join(",".join(line.split(",")[i] for i in keep)
                                   for line in lines) + "\n")
    meta = json.loads(r.meta.read_text())
    meta["definition"]["columns"] = [header[i] for i in keep]
    meta["definition_sha256"] = _sha256(meta["definition"])
    r.meta.write_text(json.dumps(meta))
    with pytest.raises(SweepError) as exc:
        run_sweep(s, spec, out=tmp_path, workers=1, resume=True, plots=False)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith("--resume: ")
    assert "it lacks t_max_u, max_u_late" in msg and "--force" in msg
    r2 = run_sweep(s, spec, out=tmp_path, workers=1, force=True, plots=False)
    assert r2.n_evaluated == 2 and np.isfinite(r2.rows()[0]["max_u_late"])
