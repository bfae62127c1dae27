"""Tests of dsclab.verify.studies.paper_data: the shipped digitized curves and compare()."""

import csv
import re

import numpy as np
import pytest
from dsclab.verify.studies.paper_data import (
    DATA_DIR,
    UNCERTAINTY,
    Comparison,
    PaperCurves,
    compare,
    paper_curves,
)
from dsclab.verify.sim.trace import Trace


def _raw(name):
    """header, rows of a shipped CSV as strings (independent of the loader)."""
    with open(DATA_DIR / name, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def _synthetic(curves: PaperCurves, *, shift: float = 0.0) -> Trace:
    """A trace on the digitized t grid that *is* the paper (blanks filled by interpolation)."""
    tr = Trace.empty(curves.t.size)
    tr.t[:] = curves.t
    for panel, (signal, row) in {"S11_dsc": ("S1", 0), "S12_dsc": ("S1", 1),
                                 "S13_dsc": ("S1", 2), "u1": ("u", 0), "u2": ("u", 1),
                                 "a1hat": ("ahat", 0), "a2hat": ("ahat", 1),
                                 "a3hat": ("ahat", 2), "a4hat": ("ahat", 3)}.items():
        t, y = curves.series(panel)
        getattr(tr, signal)[row] = np.interp(curves.t, t, y) + shift
    return tr


@pytest.fixture(scope="module")
def curves():
    return paper_curves()


# --- the shipped files ------------------------------------------------------------------

@pytest.mark.parametrize("name, n_rows", [("fig2_digitized.csv", 121),
                                          ("fig3_digitized.csv", 121),
                                          ("fig2a_path.csv", 80)])
def test_shipped_csv_row_counts(name, n_rows):
    assert len(_raw(name)[1]) == n_rows


def test_readme_ships_with_the_data():
    text = (DATA_DIR / "README.md").read_text(encoding="utf-8")
    assert "Blank cells" in text and "absolute units" in text


def test_time_grid(curves):
    # exact: the CSV holds the grid values 0.0, 0.5, ... as printed decimals
    np.testing.assert_array_equal(curves.t, np.arange(121) * 0.5)


def test_columns(curves):
    assert list(curves.fig2) == ["S11_dsc", "S11_bs", "S12_dsc", "S12_bs", "S13_dsc", "S13_bs"]
    assert list(curves.fig3) == ["u1", "u2", "a1hat", "a2hat", "a3hat", "a4hat"]
    assert all(v.shape == (121,) for v in (*curves.fig2.values(), *curves.fig3.values()))


@pytest.mark.parametrize("name, fig", [("fig2_digitized.csv", "fig2"),
                                       ("fig3_digitized.csv", "fig3")])
def test_blanks_are_nan_exactly_where_the_csv_is_empty(curves, name, fig):
    header, rows = _raw(name)
    for j, col in enumerate(header[1:], start=1):
        empty = np.array([r[j].strip() == "" for r in rows])
        values = getattr(curves, fig)[col]
        np.testing.assert_array_equal(np.isnan(values), empty, err_msg=col)
        # the filled cells are the printed numbers, parsed exactly
        np.testing.assert_array_equal(values[~empty], [float(r[j]) for r in rows if r[j]])


def test_documented_blanks(curves):
    row0 = [v[0] for v in (*curves.fig2.values(), *curves.fig3.values())]
    assert np.isnan(row0).all()                      # t = 0 is hidden by the frame line
    assert np.isnan(curves.fig2["S12_bs"]).all() and np.isnan(curves.fig2["S13_bs"]).all()
    assert np.count_nonzero(~np.isnan(curves.fig2["S11_bs"])) == 40  # the listed intervals
    a2 = curves.fig3["a2hat"]
    assert np.isnan(a2[[1, 4]]).all() and np.count_nonzero(np.isnan(a2)) == 3


@pytest.mark.parametrize("column, t, value", [
    ("S11_dsc", 60.0, 0.0115), ("S12_dsc", 2.0, -0.1220), ("S12_dsc", 5.0, -0.2626),
    ("a1hat", 60.0, 9.818), ("a1hat", 12.0, 11.303), ("a3hat", 60.0, 0.04642), ("u1", 60.0, 6.748),
    ("a4hat", 0.5, 6.644e-5), ("a4hat", 60.0, 6.814e-5),   # a4hat in absolute units
])
def test_values_from_the_readme_validation_table(curves, column, t, value):
    i = int(np.flatnonzero(curves.t == t)[0])
    assert curves.column(column)[i] == value   # exact: same decimal text as the CSV


@pytest.mark.parametrize("column, t_peak, peak", [("S11_dsc", 4.5, 0.7115),
                                                  ("S13_dsc", 9.0, 0.1116),
                                                  ("a1hat", 12.5, 11.311)])
def test_peaks_from_the_readme_validation_table(curves, column, t_peak, peak):
    y = curves.column(column)
    k = int(np.nanargmax(y))
    assert (curves.t[k], y[k]) == (t_peak, peak)


def test_path(curves):
    assert curves.path.shape == (2, 80)
    np.testing.assert_allclose(curves.path[:, 0], [1.50, 1.50], atol=0.005)  # printed to 2 dp
    assert round(float(curves.path[0, -1]), 2) == 19.96
    assert np.all(np.diff(curves.path[0, 10:]) > 0)  # past the initial turn, x increases


def test_curves_are_cached_and_read_only(curves):
    assert paper_curves() is curves
    with pytest.raises(ValueError):
        curves.fig2["S11_dsc"][1] = 0.0
    with pytest.raises(ValueError):
        curves.path[0, 0] = 0.0
    with pytest.raises(TypeError):
        curves.fig3["u1"] = np.zeros(121)


def test_unknown_column_names_the_choices(curves):
    with pytest.raises(KeyError, match="S11_dsc"):
        curves.column("S11")


def _readme_typical():
    """column → typical uncertainty, parsed from the table in the shipped README."""
    text = (DATA_DIR / "README.md").read_text(encoding="utf-8")
    out = {}
    for m in re.finditer(r"^\| (\w+) \(\d\w\) \| ±([\d.e-]+)", text, flags=re.M):
        out[m.group(1)] = float(m.group(2))   # a4hat is printed as ±0.02e-5
    m = re.search(r"^\| 2a path \| x ±([\d.]+) m, y ±([\d.]+) m", text, flags=re.M)
    out["path_x"], out["path_y"] = float(m.group(1)), float(m.group(2))
    return out


def test_uncertainty_matches_the_readme_table():
    table = _readme_typical()
    assert set(table) == set(UNCERTAINTY)
    for k, v in table.items():
        assert UNCERTAINTY[k] == pytest.approx(v, rel=1e-12), k


# --- compare --------------------------------------------------------------------------

def _on_path(curves: PaperCurves) -> Trace:
    """A trace whose robot drives exactly the digitized path (other signals NaN)."""
    tr = Trace.empty(curves.path.shape[1])
    tr.t[:] = np.linspace(0.0, 60.0, tr.n)
    tr.x1[:2] = curves.path
    return tr


def test_compare_of_the_paper_itself_is_zero(curves):
    cmp = compare(_synthetic(curves))
    path = compare(_on_path(curves)).row("path")
    cmp = Comparison(rows=cmp.rows[:-1] + [path])
    assert [r.panel for r in cmp.rows] == ["S11_dsc", "S12_dsc", "S13_dsc", "u1", "u2",
                                           "a1hat", "a2hat", "a3hat", "a4hat", "path"]
    for r in cmp.rows:
        assert r.rms_diff == pytest.approx(0.0, abs=1e-12), r.panel
        assert r.max_diff == pytest.approx(0.0, abs=1e-12), r.panel


@pytest.mark.parametrize("shift", [0.01, -0.3])
def test_compare_of_a_shifted_paper_gives_the_shift(curves, shift):
    cmp = compare(_synthetic(curves, shift=shift))
    for r in cmp.rows[:-1]:
        # tolerance: float rounding of (y + shift) - y only
        assert r.rms_diff == pytest.approx(abs(shift), rel=1e-9), r.panel
        assert r.max_diff == pytest.approx(abs(shift), rel=1e-9), r.panel
        assert r.mean_diff == pytest.approx(shift, rel=1e-9), r.panel


def test_compare_counts_only_non_blank_points(curves):
    cmp = compare(_synthetic(curves))
    for r in cmp.rows[:-1]:
        assert r.n == np.count_nonzero(~np.isnan(curves.column(r.panel))), r.panel
    assert cmp.row("u2").n == 68 and cmp.row("S11_dsc").n == 120


def test_compare_locates_the_largest_difference(curves):
    tr = _synthetic(curves)
    tr.u[0, curves.t == 30.0] += 2.0
    r = compare(tr).row("u1")
    assert (r.at, r.at_axis, r.max_diff) == (30.0, "t", pytest.approx(2.0))
    assert r.rms_diff == pytest.approx(2.0 / np.sqrt(120))


def test_compare_reports_paper_rms_and_uncertainty(curves):
    r = compare(_synthetic(curves)).row("a3hat")
    t, y = curves.series("a3hat")
    assert r.paper_rms == pytest.approx(np.sqrt(np.mean(y**2)), rel=1e-12)
    assert r.uncertainty == UNCERTAINTY["a3hat"]


def test_compare_path_distance_to_a_straight_line(curves):
    tr = _synthetic(curves)
    tr.x1[0] = np.linspace(0.0, 25.0, tr.n)   # the x axis: distance is |y| exactly
    tr.x1[1] = 0.0
    r = compare(tr).row("path")
    y = curves.path[1]
    assert r.n == 80 and r.at_axis == "x"
    assert r.rms_diff == pytest.approx(np.sqrt(np.mean(y**2)), rel=1e-12)
    assert r.max_diff == pytest.approx(y.max(), rel=1e-12)
    assert r.at == curves.path[0, np.argmax(y)]


def test_compare_path_uses_segments_not_only_vertices(curves):
    tr = _synthetic(curves)
    tr.x1[0, :] = 0.0
    tr.x1[0, 0], tr.x1[0, 1:] = -100.0, 100.0  # a long segment through the whole path
    tr.x1[1] = 3.0
    r = compare(tr).row("path")
    assert r.max_diff == pytest.approx(np.max(np.abs(curves.path[1] - 3.0)), rel=1e-12)


def test_compare_partial_run_uses_only_the_covered_times(curves):
    tr = _synthetic(curves).truncate(21)          # t = 0 .. 10 s
    assert compare(tr).row("S11_dsc").n == 20     # 0.5 .. 10 s (t = 0 is blank)


# --- the figure time offset -------------------------------------------------------------

_PANELS = ("S11_dsc", "S12_dsc", "S13_dsc", "u1", "u2", "a1hat", "a2hat", "a3hat", "a4hat")


def _delayed(curves: PaperCurves, delay: float, dt: float = 0.01) -> Trace:
    """A trace on a fine grid that is the paper delayed: sim(t + delay) = paper(t).

    ``delay`` is a multiple of ``dt`` and the digitized knots (0.5 s apart) fall on the
    grid, so interpolating the trace at t_k + delay gives the paper's value exactly.
    """
    n = int(round(60.0 / dt)) + 1
    tr = Trace.empty(n)
    tr.t[:] = np.arange(n) * dt
    for panel, (signal, row) in zip(_PANELS, [("S1", 0), ("S1", 1), ("S1", 2), ("u", 0),
                                               ("u", 1), ("ahat", 0), ("ahat", 1), ("ahat", 2),
                                               ("ahat", 3)]):
        t, y = curves.series(panel)
        getattr(tr, signal)[row] = np.interp(tr.t - delay, t, y)
    return tr


@pytest.mark.parametrize("delay", [0.25, -0.4])
def test_a_delayed_trace_matches_the_paper_only_with_its_offset(curves, delay):
    tr = _delayed(curves, delay)
    shifted, plain = compare(tr, time_offset=delay), compare(tr, time_offset=0.0)
    for panel in _PANELS:
        # tolerance: the interpolation at grid points is exact up to float rounding of t
        assert shifted.row(panel).rms_diff == pytest.approx(0.0, abs=1e-9 * max(
            1.0, shifted.row(panel).paper_rms)), panel
    # the voltage spike and the steep S11 decay do not line up without the offset
    for panel in ("S11_dsc", "u1", "a1hat"):
        assert plain.row(panel).rms_diff > 100 * max(shifted.row(panel).rms_diff, 1e-12), panel
    # a point whose shifted time leaves the run is left out
    n_plain = plain.row("S11_dsc").n
    assert shifted.row("S11_dsc").n == n_plain - (1 if delay > 0 else 0)
    assert shifted.row("S11_dsc").at_axis == "t"


def test_the_offset_defaults_to_the_traces_meta_and_survives_save_load(curves, tmp_path):
    tr = _delayed(curves, 0.25)
    assert compare(tr).row("u1").rms_diff > 0.1                # no meta: offset 0
    tr.meta["figure_time_offset"] = 0.25
    assert compare(tr).row("u1").rms_diff < 1e-9
    back = Trace.load(tr.save(tmp_path / "trace.npz"))
    assert back.meta["figure_time_offset"] == 0.25
    assert compare(back).to_dict() == compare(tr).to_dict()
    assert compare(back, time_offset=0.0).row("u1").rms_diff > 0.1   # the argument wins


def test_the_path_is_not_shifted(curves):
    tr = _on_path(curves)
    a, b = compare(tr, time_offset=0.0).row("path"), compare(tr, time_offset=0.7).row("path")
    assert a == b


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), "0.1", True])
def test_a_bad_time_offset_is_a_value_error(curves, bad):
    with pytest.raises(ValueError, match="time_offset"):
        compare(_synthetic(curves), time_offset=bad)


def test_compare_without_path_reports_nan():
    tr = _synthetic(paper_curves())               # x1 left NaN
    r = compare(tr).row("path")
    assert r.n == 0 and np.isnan(r.rms_diff)


def test_to_text_table(curves):
    tr = _synthetic(curves, shift=0.5)
    tr.x1[0], tr.x1[1] = np.linspace(0, 25, tr.n), 2.0
    lines = compare(tr).to_text().splitlines()
    header = lines[0]
    for word in ("panel", "n", "rms diff", "max diff @ t", "paper rms", "reading unc.",
                 "rms/unc.", "flag"):
        assert word in header
    assert len(lines) == 12
    assert lines[1].split()[:3] == ["S11_dsc", "120", "0.5"]
    assert lines[1].endswith("> 3x high")      # 0.5 m above the paper: 250x its 0.002 m
    assert lines[-2].startswith("path") and "@ x=" in lines[-2]
    assert lines[-1] == compare(tr).summary_line()
    lines = lines[:-1]
    # aligned: every "@" in the same column, and each "rms diff" value ends under its header
    assert len({ln.index("@") for ln in lines[1:]}) == 1
    end = header.index("rms diff") + len("rms diff")
    assert all(ln[end - 1] != " " and ln[end] == " " for ln in lines[1:])


def test_to_dict_is_json_ready(curves):
    import json
    d = compare(_synthetic(curves)).to_dict()
    assert set(d) == {"S11_dsc", "S12_dsc", "S13_dsc", "u1", "u2", "a1hat", "a2hat",
                      "a3hat", "a4hat", "path"}
    assert d["path"]["paper_rms"] is None
    assert set(d["u1"]) == {"n", "rms_diff", "max_diff", "mean_diff", "at", "at_axis",
                            "paper_rms", "uncertainty", "sim_rms", "ratio", "flagged",
                            "direction", "scale_ratio"}
    assert d["u1"]["flagged"] is False and d["u1"]["ratio"] == 0.0
    json.loads(json.dumps(d, allow_nan=False))


def test_comparison_is_frozen(curves):
    cmp = compare(_synthetic(curves))
    assert isinstance(cmp, Comparison)
    with pytest.raises(AttributeError):
        cmp.rows = []
    with pytest.raises(AttributeError):
        cmp.rows[0].n = 3


def test_compare_curves_argument_overrides_the_default(curves):
    zero = {k: np.where(np.isnan(v), np.nan, 0.0) for k, v in curves.fig2.items()}
    other = PaperCurves(t=curves.t, fig2=zero, fig3=curves.fig3, path=curves.path)
    tr = _synthetic(curves)
    r = compare(tr, other).row("S11_dsc")
    assert r.paper_rms == 0.0 and r.rms_diff > 0.1


# --- the real simulation --------------------------------------------------------------

@pytest.fixture(scope="module")
def noise_free():
    from dsclab.design.scenario import Scenario
    from dsclab.verify.sim.simulation import simulate
    return simulate(Scenario.load("paper-noise-free"))


def test_simulated_path_is_within_reading_error_of_the_paper(noise_free):
    r = compare(noise_free).row("path")
    assert r.rms_diff < r.uncertainty


def test_estimates_far_from_the_paper_are_flagged(noise_free):
    """â2..â4 differ from Fig. 3 by far more than the reading error; â4 is ~20x low."""
    cmp = compare(noise_free)
    flagged = {r.panel for r in cmp.flagged()}
    assert {"a2hat", "a3hat", "a4hat"} <= flagged and "path" not in flagged
    a4 = cmp.row("a4hat")
    assert a4.direction == "low" and a4.scale_ratio < 0.1
    line = cmp.summary_line()
    assert line.startswith(f"{len(flagged)} of 10 panels differ")
    assert "a4hat" in line and "low" in line


def test_simulated_errors_are_close_to_the_paper(noise_free):
    # a coarse guard of the reproduction (today 14 %, 25 %, 14 %): each tracking-error
    # curve within 30 % of its own rms scale; final voltage within 0.1 V of the printed 6.75 V
    cmp = compare(noise_free)
    for panel in ("S11_dsc", "S12_dsc", "S13_dsc"):
        r = cmp.row(panel)
        assert r.rms_diff < 0.3 * r.paper_rms, panel
    assert abs(noise_free.u[0, -1] - 6.748) < 0.1
