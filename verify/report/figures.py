"""The paper's Fig. 2 and Fig. 3 redrawn from a simulation, with the digitized curves on top.

Each figure is a 2×2 :class:`matplotlib.figure.Figure` laid out like the paper's.  The
simulation is drawn as lines (solid for the first signal of a panel, dash-dot for the
second, as in the paper), the digitized paper curves of :mod:`dsclab.verify.report.paper_data`
as small hollow markers labelled ``"paper, digitized ..."``, and an optional second
trace (``other``) as thin grey lines (dashed; dotted for a panel's second signal).
Fig. 3(a) keeps the paper's ±15 V axis and names the extreme voltage when it is off scale.  No pyplot state is used: figures are
rendered with the Agg canvas and saved with :meth:`Figure.savefig`.

Examples
--------
>>> import numpy as np
>>> from dsclab.verify.sim.trace import Trace
>>> tr = Trace.empty(61); tr.t[:] = np.linspace(0, 60, 61)
>>> for k in ('x1', 'ref', 'S1', 'u', 'ahat'):
...     getattr(tr, k)[:] = 0.0
>>> fig = fig3(tr)
>>> [ax.get_title(loc='left') for ax in fig.axes]
['(a) control inputs', '(b) estimates â1, â2', '(c) estimate â3', '(d) estimate â4']
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import ScalarFormatter

from ...design.usertext import mpl_literal
from ..sim.trace import DPI, Trace
from .paper_data import PaperCurves, paper_curves

__all__ = ["fig2", "fig3", "save_figures", "DPI"]

_T_END = 60.0           # the paper's horizon (s)
_SIM = dict(lw=1.4)
_OTHER = dict(color="0.35", lw=0.8)
_OTHER_LS = ("--", ":")  # first / second signal of a panel
_MARK = dict(ls="none", ms=3.5, mfc="none", mew=0.8)
_DASHDOT = "-."
_U_LIM = (-15.0, 15.0)  # the paper's Fig. 3(a) voltage axis (V)


def _new_figure(trace: Trace, name: str) -> tuple[Figure, list[Axes]]:
    fig = Figure(figsize=(12, 8.2), layout="constrained")
    FigureCanvasAgg(fig)  # render with Agg, independent of pyplot's backend
    axes = list(fig.subplots(2, 2).ravel())
    meta = trace.meta
    run = ", ".join(p for p in (meta.get("integrator"),
                                f"dt = {meta['dt']:g} s" if "dt" in meta else None,
                                {True: "with disturbance", False: "noise-free"}.get(
                                    meta.get("noise"))) if p)
    fig.suptitle(f"{name}: scenario {mpl_literal(str(meta.get('scenario', '(unnamed)')))}"
                 + (f" ({run})" if run else ""))
    return fig, axes


def _decorate(ax: Axes, title: str, xlabel: str, ylabel: str, loc: str) -> None:
    ax.set_title(title, loc="left")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, lw=0.4, alpha=0.6)
    ax.legend(loc=loc, fontsize="small")


def _time_limits(ax: Axes, trace: Trace) -> None:
    ax.set_xlim(0.0, max(_T_END, float(np.nanmax(trace.t))))


def _sim(ax: Axes, trace: Trace, y: np.ndarray, *, label: str, color: str = "C0",
         ls: str = "-") -> None:
    ax.plot(trace.t, y, color=color, ls=ls, label=label, **_SIM)


def _paper(ax: Axes, curves: PaperCurves, column: str, *, label: str, color: str = "C3",
           marker: str = "o") -> None:
    t, y = curves.series(column)
    if t.size:
        ax.plot(t, y, marker=marker, color=color, label=label, **_MARK)


def _other(ax: Axes, other: Trace | None, label: str, signal: str, rows: tuple[int, ...],
           names: tuple[str, ...] = ()) -> None:
    """Rows of ``other.<signal>`` against time (or x1[1] against x1[0] for the path)."""
    if other is None:
        return
    if signal == "path":
        ax.plot(other.x1[0], other.x1[1], label=mpl_literal(label), ls=_OTHER_LS[0], **_OTHER)
        return
    for i, name, ls in zip(rows, names or ("",), _OTHER_LS):
        ax.plot(other.t, getattr(other, signal)[i],
                label=mpl_literal(f"{label} ({name})" if name else label), ls=ls, **_OTHER)


def fig2(trace: Trace, *, paper: PaperCurves | None = None, path: str | Path | None = None,
         other: Trace | None = None, other_label: str | None = None,
         backstepping: Trace | None = None) -> Figure:
    """Fig. 2: (a) x–y trajectory, (b) S11, (c) S12, (d) S̄13 against time.

    Parameters
    ----------
    trace
        The simulated run (``x1``, ``ref`` and ``S1`` are drawn).
    paper
        Digitized curves to overlay; default :func:`~dsclab.verify.report.paper_data.paper_curves`.
    path
        If given, also save the figure there as PNG (dpi :data:`DPI`).
    other
        A second run drawn as thin dashed lines (e.g. noise-free next to noisy).
    other_label
        Legend label of ``other``; default ``"other"``.
    backstepping
        The same run with the backstepping controller, drawn dash-dot in
        (b)–(d) as in the paper.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import numpy as np
    >>> from dsclab.verify.sim.trace import Trace
    >>> tr = Trace.empty(61); tr.t[:] = np.linspace(0, 60, 61)
    >>> tr.x1[:] = 0.0; tr.ref[:] = 0.0; tr.S1[:] = 0.0
    >>> fig = fig2(tr, backstepping=tr)
    >>> len(fig.axes), [float(v) for v in fig.axes[1].get_xlim()]
    (4, [0.0, 60.0])
    """
    curves = paper_curves() if paper is None else paper
    label = other_label or "other"
    fig, (a, b, c, d) = _new_figure(trace, "Fig. 2")
    a.plot(trace.x1[0], trace.x1[1], color="C0", label="robot (simulated)", **_SIM)
    a.plot(trace.ref[0], trace.ref[1], color="k", ls=_DASHDOT, lw=1.0, label="reference")
    a.plot(*curves.path, marker="o", color="C3", label="paper, digitized", **_MARK)
    _other(a, other, label, "path", ())
    _decorate(a, "(a) trajectory", "x (m)", "y (m)", "lower right")
    panels = ((b, "S11", "(b) tracking error S11", "S11 (m)", "upper right"),
              (c, "S12", "(c) tracking error S12", "S12 (m)", "lower right"),
              (d, "S13", "(d) tracking error S̄13", "S̄13 (rad)", "lower right"))
    for i, (ax, name, title, ylabel, loc) in enumerate(panels):
        _sim(ax, trace, trace.S1[i], label="DSC (simulated)")
        if backstepping is not None:
            _sim(ax, backstepping, backstepping.S1[i], label="backstepping (simulated)",
                 color="C2", ls=_DASHDOT)
        _paper(ax, curves, f"{name}_dsc", label="paper, digitized (DSC)")
        _paper(ax, curves, f"{name}_bs", label="paper, digitized (backstepping)",
               color="C2", marker="s")
        _other(ax, other, label, "S1", (i,))
        _time_limits(ax, trace)
        _decorate(ax, title, "time t (s)", ylabel, loc)
    return _maybe_save(fig, path)


def _two_curves(ax: Axes, trace: Trace, other: Trace | None, curves: PaperCurves, *,
                signal: str, rows: tuple[int, int], names: tuple[str, str],
                columns: tuple[str, str], label: str) -> None:
    """Solid first / dash-dot second signal, both digitized curves, optional other."""
    y = getattr(trace, signal)
    _sim(ax, trace, y[rows[0]], label=f"{names[0]} (simulated)")
    _sim(ax, trace, y[rows[1]], label=f"{names[1]} (simulated)", color="C1", ls=_DASHDOT)
    _paper(ax, curves, columns[0], label=f"paper, digitized ({names[0]})")
    _paper(ax, curves, columns[1], label=f"paper, digitized ({names[1]})", color="C4",
           marker="s")
    _other(ax, other, label, signal, rows, names)
    _time_limits(ax, trace)


def fig3(trace: Trace, *, paper: PaperCurves | None = None, path: str | Path | None = None,
         other: Trace | None = None, other_label: str | None = None) -> Figure:
    """Fig. 3: (a) u1, u2, (b) â1, â2, (c) â3, (d) â4 against time.

    Parameters
    ----------
    trace
        The simulated run (``u`` and ``ahat`` are drawn).
    paper, path, other, other_label
        As for :func:`fig2`.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import io, numpy as np
    >>> from dsclab.verify.sim.trace import Trace
    >>> tr = Trace.empty(61); tr.t[:] = np.linspace(0, 60, 61)
    >>> tr.u[:] = 0.0; tr.ahat[:] = np.linspace(0, 7e-5, 61)
    >>> fig = fig3(tr)
    >>> fig.savefig(io.BytesIO(), format='png')  # draw, so the axis offset text is set
    >>> '10^{−5}' in fig.axes[3].yaxis.get_offset_text().get_text()
    True
    """
    curves = paper_curves() if paper is None else paper
    label = other_label or "other"
    fig, (a, b, c, d) = _new_figure(trace, "Fig. 3")
    _two_curves(a, trace, other, curves, signal="u", rows=(0, 1), names=("u1", "u2"),
                columns=("u1", "u2"), label=label)
    _decorate(a, "(a) control inputs", "time t (s)", "u1, u2 (V)", "lower right")
    _clip_voltage(a, trace)
    _two_curves(b, trace, other, curves, signal="ahat", rows=(0, 1), names=("â1", "â2"),
                columns=("a1hat", "a2hat"), label=label)
    _decorate(b, "(b) estimates â1, â2", "time t (s)", "â1, â2", "center right")
    for ax, i, loc in ((c, 2, "upper left"), (d, 3, "center right")):
        name = f"â{i + 1}"
        _sim(ax, trace, trace.ahat[i], label=f"{name} (simulated)")
        _paper(ax, curves, f"a{i + 1}hat", label=f"paper, digitized ({name})")
        _other(ax, other, label, "ahat", (i,))
        _time_limits(ax, trace)
        _decorate(ax, f"({'cd'[i - 2]}) estimate {name}", "time t (s)", name, loc)
    fmt = ScalarFormatter(useMathText=True)
    fmt.set_powerlimits((0, 0))  # always "×10⁻⁵" style, as in the paper
    d.yaxis.set_major_formatter(fmt)
    return _maybe_save(fig, path)


def _clip_voltage(ax: Axes, trace: Trace) -> None:
    """Use the paper's ±15 V axis; name the extreme value if the run leaves it."""
    ax.set_ylim(*_U_LIM)
    u = np.where(np.isfinite(trace.u), trace.u, 0.0)
    j, k = np.unravel_index(np.argmax(np.abs(u)), u.shape)
    if not _U_LIM[0] <= u[j, k] <= _U_LIM[1]:
        ax.text(0.02, 0.97, f"off scale: u{j + 1} = {u[j, k]:.1f} V at t = {trace.t[k]:.3g} s",
                transform=ax.transAxes, va="top", fontsize="small",
                bbox=dict(fc="white", ec="0.7", lw=0.5))


def _maybe_save(fig: Figure, path: str | Path | None) -> Figure:
    if path is not None:
        fig.savefig(path, dpi=DPI)
    return fig


def save_figures(trace: Trace, out_dir: str | Path, *, other: Trace | None = None,
                 other_label: str | None = None,
                 backstepping: Trace | None = None) -> dict[str, Path]:
    """Write ``fig2.png`` and ``fig3.png`` of ``trace`` into ``out_dir`` (created if needed).

    Parameters
    ----------
    trace
        The simulated run.
    out_dir
        Output folder.
    other, other_label, backstepping
        As for :func:`fig2` (``backstepping`` is drawn in Fig. 2 only).

    Returns
    -------
    dict
        ``{'fig2': path, 'fig3': path}``.

    Examples
    --------
    >>> import tempfile, numpy as np
    >>> from dsclab.verify.sim.trace import Trace
    >>> tr = Trace.empty(61); tr.t[:] = np.linspace(0, 60, 61)
    >>> for k in ('x1', 'ref', 'S1', 'u', 'ahat'):
    ...     getattr(tr, k)[:] = 0.0
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     out = save_figures(tr, tmp)
    ...     sorted(out), out['fig2'].stat().st_size > 0
    (['fig2', 'fig3'], True)
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    out = {}
    out["fig2"] = out_dir / "fig2.png"
    fig2(trace, path=out["fig2"], other=other, other_label=other_label, backstepping=backstepping)
    out["fig3"] = out_dir / "fig3.png"
    fig3(trace, path=out["fig3"], other=other, other_label=other_label)
    return out
