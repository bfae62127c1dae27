"""The figures of a sweep: metrics against each parameter, overviews, heatmaps of a 2-D grid.

Every panel shows one of :data:`~.spec.KEY_METRICS`.  A metric that takes the same
value in every run a panel draws (:func:`~dsclab.verify.sim.metrics.constant_metrics`,
relative spread at most :data:`~dsclab.verify.sim.metrics.CONSTANT_RTOL`) is drawn
grey on a grey background with the note ``constant: 26.32 V in every run (at t = 0 s)``:
a flat line there is a fact about the metric, not about the parameter.  Curves of
several parameters get distinct colours (tab10 up to 10 curves, tab20 beyond) and,
past 10, distinct markers and line styles too.

Examples
--------
>>> import tempfile
>>> rows = [{"varied": "k1", "k1": v, "diverged": 0.0, "rms_S11": 0.1 / v, "max_u": 20.0,
...          "t_max_u": 0.0, "max_u_late": 2.0 * v, "max_ia_late": 0.5 * v,
...          "energy": 100.0 * v, "settle_time": 5.0} for v in (1.0, 2.0, 4.0)]
>>> with tempfile.TemporaryDirectory() as d:
...     paths = plot_sweep(SweepSpec.parse("k1=1,2,4"), rows, d, scenario=Scenario.load('paper'))
...     names = [p.name for p in paths]
>>> names, _label("rms_S11"), _label("diverged")
(['oat_k1.png'], 'rms_S11 (m)', 'diverged (dimensionless)')
>>> sorted(constant_panels(rows))
['max_u', 'settle_time']
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ....design.scenario import Scenario
from ....design.usertext import mpl_literal
from ...sim.metrics import Constant, axis_label, constant_metrics
from .spec import KEY_METRICS, PARAMETER_UNITS, Axis, SweepSpec

__all__ = ["plot_sweep", "constant_panels", "curve_styles"]

_DPI = 110


def _new_figure(nrows: int, ncols: int, size, *, layout: str | None = "constrained"):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=size, layout=layout)
    FigureCanvasAgg(fig)
    return fig, np.atleast_1d(fig.subplots(nrows, ncols)).ravel()


def _line_figure(size):
    """A 2×3 figure with fixed margins (constrained layout costs more than the drawing)."""
    fig, axes = _new_figure(2, 3, size, layout=None)
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.08, top=0.92, wspace=0.3, hspace=0.3)
    return fig, axes


def _label(m: str) -> str:
    return axis_label(m)


def _param_label(name: str) -> str:
    """``k1 (SI)``, ``tau2 (s)``, ``n1 (dimensionless)``: a swept parameter with its unit."""
    unit = PARAMETER_UNITS.get(name)
    return name if unit is None else f"{name} ({unit or 'dimensionless'})"


def constant_panels(rows: list[dict], metrics=KEY_METRICS) -> dict[str, Constant]:
    """The metrics among ``metrics`` that do not vary over ``rows`` (drawn greyed).

    The criterion is :func:`~dsclab.verify.sim.metrics.constant_metrics`; a
    metric missing from the rows (a results.csv of an older layout) is left out.
    """
    present = [m for m in metrics if rows and all(m in r for r in rows)]
    return constant_metrics(rows, present)


def curve_styles(n: int) -> list[dict]:
    """Matplotlib keywords for ``n`` curves in one axes, no two alike.

    Up to 10 curves: the tab10 colours, solid, round markers.  More: the 20
    colours of tab20 (dark and light of 10 hues), and the markers and line styles
    cycle as well, so no two curves share colour, marker and style.

    Examples
    --------
    >>> st = curve_styles(17)
    >>> len({s['color'] for s in st}), len({(s['color'], s['marker'], s['ls']) for s in st})
    (17, 17)
    >>> curve_styles(3)[2]['marker'], curve_styles(3)[2]['ls']
    ('o', '-')
    """
    from matplotlib import colormaps
    if n <= 10:
        cmap = colormaps["tab10"]
        return [{"color": cmap(k), "marker": "o", "ls": "-"} for k in range(n)]
    cmap = colormaps["tab20"]
    markers = ("o", "s", "^", "D", "v", "P", "X")
    styles = ("-", "--", "-.", ":")
    # dark shades of the 10 hues first, then the light ones: neighbours differ in hue
    order = [2 * k for k in range(10)] + [2 * k + 1 for k in range(10)]
    return [{"color": cmap(order[k % 20]), "marker": markers[k % len(markers)],
             "ls": styles[(k // 10) % len(styles)]} for k in range(n)]


def _grey(ax, const: Constant, *, keep: bool = True) -> None:
    """Mark ``ax`` as showing a metric that does not vary (grey background, the note)."""
    ax.set_facecolor("0.93")
    ax.text(0.5, 0.5 if not keep else 0.88, const.note(), transform=ax.transAxes,
            ha="center", va="center", fontsize=7, color="0.25",
            bbox={"boxstyle": "round", "fc": "white", "ec": "0.6", "alpha": 0.9})


def _log_x(ax, values, *, at_most: int = 6) -> None:
    """Log x axis with ticks at (some of) the swept values, labelled plainly."""
    from matplotlib.ticker import NullFormatter
    vals = sorted({float(v) for v in values if np.isfinite(v) and v > 0})
    ax.set_xscale("log")
    if vals:
        step = max(1, math.ceil(len(vals) / at_most))
        ticks = vals[::step] if vals[::step][-1] == vals[-1] else vals[::step] + [vals[-1]]
        ax.set_xticks(ticks, [f"{v:.3g}" for v in ticks])
    ax.xaxis.set_minor_formatter(NullFormatter())


def _floor_span(ax, y, rel: float = 1e-3) -> None:
    """Show a nearly constant metric as flat (y span at least ``rel`` of its size)."""
    y = np.asarray(y, dtype=float)
    y = y[np.isfinite(y)]
    if y.size == 0:
        return
    mid, span = 0.5 * (y.max() + y.min()), y.max() - y.min()
    need = rel * max(abs(mid), 1e-300)
    if span < need:
        ax.set_ylim(mid - need, mid + need)
    ax.ticklabel_format(axis="y", useOffset=False)


def _oat_figure(axis: Axis, rows: list[dict], base: float, title: str):
    fig, axes = _line_figure((14, 7))
    x = np.array([r[axis.name] for r in rows], dtype=float)
    div = np.array([bool(r["diverged"]) for r in rows])
    xs = np.array(sorted(set(x.tolist())))
    const = constant_panels(rows)
    for ax, m in zip(axes, KEY_METRICS):
        if m not in rows[0]:
            ax.set_visible(False)
            continue
        y = np.array([r[m] for r in rows], dtype=float)
        ok = np.isfinite(y)
        ax.plot(x[ok], y[ok], ".", color="0.55", ms=4, label="each seed" if len(x) > len(xs)
                else None)
        mean = np.array([np.nanmean(y[(x == v)]) if np.any(ok & (x == v)) else np.nan
                         for v in xs])
        ax.plot(xs, mean, "-o", color="0.5" if m in const else "C0", ms=4, lw=1.4,
                label="mean over seeds" if len(x) > len(xs) else m)
        if m in const:
            _grey(ax, const[m])
        if div.any():
            ax.plot(x[div], np.full(div.sum(), 0.03), "x", color="C3", ms=7, mew=1.6,
                    transform=ax.get_xaxis_transform(), label="diverged", clip_on=False)
        if np.isfinite(base):
            ax.axvline(base, color="0.3", ls=":", lw=1, label="scenario value")
        if axis.log:
            _log_x(ax, xs)
        _floor_span(ax, y)
        ax.set_xlabel(_param_label(axis.name))
        ax.set_ylabel(_label(m))
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    fig.suptitle(title)
    return fig


def _overview_figure(spec: SweepSpec, rows: list[dict], scenario: Scenario, title: str):
    fig, axes = _line_figure((15, 8.5))
    styles = curve_styles(len(spec.axes))
    const = constant_panels(rows)
    for ax, m in zip(axes, KEY_METRICS):
        if not rows or m not in rows[0]:
            ax.set_visible(False)
            continue
        ratios: list[float] = []
        for k, a in enumerate(spec.axes):
            base = a.base(scenario)
            sel = [r for r in rows if r["varied"] == a.name]
            xs = np.array(sorted({r[a.name] for r in sel}))
            if not np.isfinite(base) or base <= 0 or xs.size == 0:
                continue
            y = np.array([np.nanmean([r[m] for r in sel if r[a.name] == v])
                          if any(np.isfinite(r[m]) for r in sel if r[a.name] == v) else np.nan
                          for v in xs])
            st = dict(styles[k])
            if m in const:
                st["color"] = "0.5"
            ax.plot(xs / base, y, ms=3.5, lw=1.1, label=a.name, **st)
            ratios += (xs / base).tolist()
        _log_x(ax, [float(f"{v:.3g}") for v in ratios] + [1.0], at_most=7)
        ax.axvline(1.0, color="0.3", ls=":", lw=1)
        if m in const:
            _grey(ax, const[m])
        ax.set_xlabel("parameter value / scenario value (dimensionless)")
        ax.set_ylabel(_label(m))
        ax.grid(True, alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    if handles:   # one legend for all panels, outside them: it hides no curve
        fig.subplots_adjust(right=0.86)
        fig.legend(handles, labels, loc="center right", fontsize=8, title="varied",
                   title_fontsize=8, frameon=False)
    fig.suptitle(title)
    return fig


def _grid_figure(a: Axis, b: Axis, rows: list[dict], title: str):
    fig, axes = _new_figure(2, 3, (15, 8.5))
    const = constant_panels(rows)
    ia = {v: i for i, v in enumerate(a.values)}
    ib = {v: i for i, v in enumerate(b.values)}
    div = np.zeros((len(b.values), len(a.values)))
    for r in rows:
        div[ib[r[b.name]], ia[r[a.name]]] += bool(r["diverged"])
    for ax, m in zip(axes, KEY_METRICS):
        if not rows or m not in rows[0]:
            ax.set_visible(False)
            continue
        tot = np.zeros_like(div)
        cnt = np.zeros_like(div)
        for r in rows:
            v = r[m]
            if np.isfinite(v):
                tot[ib[r[b.name]], ia[r[a.name]]] += v
                cnt[ib[r[b.name]], ia[r[a.name]]] += 1
        with np.errstate(invalid="ignore", divide="ignore"):
            z = np.where(cnt > 0, tot / np.maximum(cnt, 1), np.nan)
        mesh = ax.pcolormesh(np.arange(len(a.values) + 1) - 0.5,
                             np.arange(len(b.values) + 1) - 0.5,
                             np.ma.masked_invalid(z), shading="flat",
                             cmap="Greys" if m in const else "viridis")
        fig.colorbar(mesh, ax=ax, label=_label(m))
        if m in const:
            _grey(ax, const[m], keep=False)
        jj, ii = np.nonzero(div)
        if jj.size:
            ax.plot(ii, jj, "x", color="C3", ms=8, mew=1.8)
        for axis_obj, setter, ticks in ((a, ax.set_xticks, len(a.values)),
                                        (b, ax.set_yticks, len(b.values))):
            step = max(1, ticks // 8)
            idx = list(range(0, ticks, step))
            setter(idx, [f"{axis_obj.values[i]:.3g}" for i in idx])
        ax.set_xlabel(_param_label(a.name) + (", log-spaced" if a.log else ""))
        ax.set_ylabel(_param_label(b.name) + (", log-spaced" if b.log else ""))
    n_seeds = max(1, round(len(rows) / div.size))
    fig.suptitle(title + (f" (mean over {n_seeds} seeds)" if n_seeds > 1 else "")
                 + ("; ×: diverged (in any seed)" if div.any() else ""))
    return fig


def _panels_figure(spec: SweepSpec, rows: list[dict], scenario: Scenario, metric: str,
                   title: str):
    """One small panel per parameter: ``metric`` against the parameter."""
    n = len(spec.axes)
    ncols = min(n, 5)
    nrows = math.ceil(n / ncols)
    fig, axes = _new_figure(nrows, ncols, (2.6 * ncols + 0.6, 2.1 * nrows + 0.8),
                            layout=None)
    fig.subplots_adjust(left=0.07, right=0.99, bottom=0.07, top=1 - 0.8 / (2.1 * nrows + 0.8),
                        wspace=0.4, hspace=0.75)
    for k, (ax, a) in enumerate(zip(axes, spec.axes)):
        sel = [r for r in rows if r["varied"] in (a.name, "grid")]
        xs = np.array(sorted({r[a.name] for r in sel}))
        y = np.array([np.nanmean([r[metric] for r in sel if r[a.name] == v])
                      if any(np.isfinite(r[metric]) for r in sel if r[a.name] == v) else np.nan
                      for v in xs])
        const = constant_panels(sel, (metric,))
        ax.plot(xs, y, marker="o", ms=3, lw=1.1, color="0.5" if const else "C0")
        if const:
            ax.set_facecolor("0.93")
            ax.text(0.5, 0.5, "constant:\n" + const[metric].note()[len("constant: "):],
                    transform=ax.transAxes, ha="center", va="center", fontsize=6.5,
                    color="0.25", bbox={"boxstyle": "round", "fc": "white", "ec": "0.6"})
        bad = [r[a.name] for r in sel if r["diverged"]]
        if bad:
            ax.plot(bad, np.full(len(bad), 0.05), "x", color="C3", ms=6, mew=1.4,
                    transform=ax.get_xaxis_transform(), clip_on=False)
        base = a.base(scenario)
        if np.isfinite(base):
            ax.axvline(base, color="0.3", ls=":", lw=1)
        if a.log:
            _log_x(ax, xs, at_most=3)
        _floor_span(ax, y)
        ax.set_title(a.name, fontsize=9)
        ax.set_xlabel(_param_label(a.name), fontsize=7, labelpad=1)
        if k % ncols == 0:
            ax.set_ylabel(_label(metric), fontsize=7)
        ax.tick_params(labelsize=7)
        ax.grid(True, alpha=0.3)
    for ax in axes[n:]:
        ax.set_visible(False)
    fig.suptitle(f"{title}: {_label(metric)} (dotted: scenario value; x: diverged)",
                 fontsize=10)
    return fig


def plot_sweep(spec: SweepSpec, rows: list[dict], out: str | Path, *,
               scenario: Scenario, detail: bool = True) -> list[Path]:
    """Draw the sweep's plots into ``out`` (created); returns the PNGs written.

    One-at-a-time (and a grid of one parameter): with ``detail``, ``oat_NAME.png``
    per parameter, :data:`KEY_METRICS` against the parameter (each seed as a dot,
    the mean over seeds as a line, diverged runs as red crosses at the bottom,
    the scenario's value dotted; log axis for ``log:`` specs); with several
    parameters also ``oat_overview.png`` (every parameter against value /
    scenario value, the key metrics) and ``oat_panels.png`` (one small panel of
    rms_S11 per parameter).  A grid of two parameters: ``grid_A_B.png``,
    heatmaps of the key metrics (mean over seeds; diverged cells crossed).
    A panel whose metric does not vary over its runs is greyed with a note
    (:func:`constant_panels`).
    Larger grids are not drawn.
    """
    out = Path(out)
    written: list[Path] = []
    title = f"sweep of scenario {mpl_literal(repr(scenario.name))}"
    if spec.mode == "grid" and len(spec.axes) == 2:
        a, b = spec.axes
        out.mkdir(parents=True, exist_ok=True)
        path = out / f"grid_{a.name}_{b.name}.png"
        _grid_figure(a, b, rows, f"{title}: {a.name} × {b.name}").savefig(path, dpi=_DPI)
        return [path]
    if spec.mode == "grid" and len(spec.axes) > 2:
        return []
    out.mkdir(parents=True, exist_ok=True)
    for a in spec.axes if detail else ():
        sel = [r for r in rows if r["varied"] in (a.name, "grid")]
        if not sel:
            continue
        path = out / f"oat_{a.name}.png"
        _oat_figure(a, sel, a.base(scenario), f"{title}: {a.name} varied alone"
                    ).savefig(path, dpi=_DPI)
        written.append(path)
    if len(spec.axes) > 1:
        path = out / "oat_overview.png"
        _overview_figure(spec, rows, scenario, f"{title}: one parameter at a time"
                         ).savefig(path, dpi=_DPI)
        written.append(path)
        path = out / "oat_panels.png"
        _panels_figure(spec, rows, scenario, "rms_S11", title).savefig(path, dpi=_DPI)
        written.append(path)
    return written
