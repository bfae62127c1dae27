"""The paper's Fig. 2 and Fig. 3 redrawn from a simulation, with the digitized curves on top.

Each figure is a 2×2 :class:`matplotlib.figure.Figure` laid out like the paper's.  The
simulation is drawn as lines (solid for the first signal of a panel, dash-dot for the
second, as in the paper), the digitized paper curves of :mod:`dsclab.verify.studies.paper_data`
as small hollow markers labelled ``"paper, digitized ..."``, and an optional second
trace (``other``) as thin dark lines (dashed; dotted for a panel's second signal).

The digitized curves are drawn only for a run that can be compared with them:
by default (``paper="auto"``) when
:func:`~dsclab.verify.studies.paper_data.compares_with_paper` holds for the
scenario (or, without one, the trace), i.e. the run tracks the paper's reference
from the paper's initial posture and reference pose; a custom scenario gets its own
curves only, and the title says so.  The digitized curves are drawn at the
simulation's time t + ``trace.meta["figure_time_offset"]`` (0 when absent) of each
figure time t, as :func:`~dsclab.verify.studies.paper_data.compare` measures them;
with an offset, the title names it.  The trajectory panel has equal x and y scales, so a circle
is round.  Thinner curves are drawn above thicker ones (DSC thickest, then
backstepping, then ``other``), and a curve that coincides with the DSC curve
within :data:`COINCIDE_RTOL` of the panel's range says so in its legend label
("coincides with DSC"; in Fig. 3 "coincides with the simulated u1", ...), so a
legend entry never names a curve one cannot see.
Fig. 3(a) keeps the paper's ±15 V axis and names the extreme voltage when it is off scale.
No pyplot state is used: figures are rendered with the Agg canvas and saved with
:meth:`Figure.savefig`.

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
>>> any('paper' in ln.get_label() for ax in fig.axes for ln in ax.get_lines())
False
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import ScalarFormatter

from ...design.scenario import Scenario
from ...design.usertext import mpl_literal
from ..sim.trace import DPI, Trace
from ..studies.paper_data import PaperCurves, compares_with_paper, paper_curves

__all__ = ["fig2", "fig3", "save_figures", "resolve_paper", "coincides", "COINCIDE_RTOL",
           "COINCIDES_NOTE", "DPI"]

#: Two curves of a panel "coincide" when they differ by at most this fraction of the
#: panel's y range everywhere (0.5 %, about 1.5 pixels of a saved panel: closer than
#: that, the upper line hides the lower one).
COINCIDE_RTOL = 0.005
#: Appended to the legend label of a curve that coincides with the DSC curve.
COINCIDES_NOTE = "coincides with DSC"

_T_END = 60.0           # the paper's horizon (s)
# z-order: thick DSC at the bottom, thinner curves above it, markers on top
_SIM = dict(lw=2.0, zorder=2)
_SECOND = dict(lw=1.3, zorder=3)      # a panel's second signal, or backstepping
_OTHER = dict(color="0.1", lw=0.8, zorder=4)
_OTHER_LS = ("--", ":")  # first / second signal of a panel
_MARK = dict(ls="none", ms=3.5, mfc="none", mew=0.8, zorder=5)
_DASHDOT = "-."
_U_LIM = (-15.0, 15.0)  # the paper's Fig. 3(a) voltage axis (V)


def resolve_paper(paper, trace: Trace, scenario: Scenario | None = None) -> PaperCurves | None:
    """The digitized curves a figure of ``trace`` overlays, or None.

    Parameters
    ----------
    paper : "auto", PaperCurves or None
        ``"auto"``: :func:`~dsclab.verify.studies.paper_data.paper_curves` when
        :func:`~dsclab.verify.studies.paper_data.compares_with_paper` holds for
        ``scenario`` (or, when it is None, for ``trace``), else None.  A
        :class:`PaperCurves` is used as given; None draws no paper curve.
    trace, scenario
        The run drawn and, when known, its scenario.

    Examples
    --------
    >>> import numpy as np
    >>> tr = Trace.empty(3); tr.t[:] = [0, 1, 2]
    >>> for k in ('x1', 'ref', 'x2', 'x3', 'ahat'):
    ...     getattr(tr, k)[:] = 0.0
    >>> resolve_paper("auto", tr) is None   # not the paper's initial posture
    True
    >>> resolve_paper("auto", tr, Scenario.paper()) is paper_curves()
    True
    """
    if isinstance(paper, PaperCurves) or paper is None:
        return paper
    if isinstance(paper, str) and paper == "auto":
        return paper_curves() if compares_with_paper(trace if scenario is None else scenario) \
            else None
    raise TypeError(f"paper: expected 'auto', a PaperCurves or None, got {paper!r}")


def coincides(t: np.ndarray, y: np.ndarray, t_other: np.ndarray, y_other: np.ndarray, *,
              span: float | None = None, rtol: float = COINCIDE_RTOL) -> bool:
    """Whether the curve ``(t_other, y_other)`` lies on ``(t, y)`` within ``rtol`` × ``span``.

    ``y_other`` is interpolated at ``t``; ``span`` defaults to the y range of
    both curves.  A curve that does not cover the time span of ``(t, y)``, or
    has no finite point, does not coincide.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0, 10, 101); y = np.sin(t)
    >>> coincides(t, y, t, y + 0.001), coincides(t, y, t, y + 0.05)
    (True, False)
    >>> coincides(t, y, t[:50], y[:50])   # ends early
    False
    """
    t, y, t_other, y_other = (np.asarray(v, float) for v in (t, y, t_other, y_other))
    ok = np.isfinite(t_other) & np.isfinite(y_other)
    if not ok.any() or not np.isfinite(y).any():
        return False
    t_other, y_other = t_other[ok], y_other[ok]
    if t_other[0] > t[0] + 1e-9 or t_other[-1] < np.nanmax(t) - 1e-9:
        return False
    yo = np.interp(t, t_other, y_other)
    both = np.concatenate([y[np.isfinite(y)], y_other])
    if span is None:
        span = float(np.max(both) - np.min(both))
    if not span > 0:
        span = max(float(np.max(np.abs(both))), 1.0)
    d = np.abs(yo - y)
    return bool(np.all(np.isfinite(d)) and np.max(d) <= rtol * span)


def _note(label: str, same: bool, what: str = "DSC") -> str:
    """``label``, plus "coincides with DSC" (or with another ``what``) when ``same``.

    The note joins a closing parenthesis of ``label``: "noise-free (u1, coincides with ...)".

    Examples
    --------
    >>> _note("noise-free", True), _note("noise-free (u1)", True, "the simulated u1")
    ('noise-free (coincides with DSC)', 'noise-free (u1, coincides with the simulated u1)')
    """
    if not same:
        return label
    note = COINCIDES_NOTE if what == "DSC" else f"coincides with {what}"
    return f"{label[:-1]}, {note})" if label.endswith(")") else f"{label} ({note})"


def _new_figure(trace: Trace, name: str, curves: PaperCurves | None) -> tuple[Figure, list[Axes]]:
    fig = Figure(figsize=(12, 8.2), layout="constrained")
    FigureCanvasAgg(fig)  # render with Agg, independent of pyplot's backend
    axes = list(fig.subplots(2, 2).ravel())
    meta = trace.meta
    run = ", ".join(p for p in (meta.get("integrator"),
                                f"dt = {meta['dt']:g} s" if "dt" in meta else None,
                                {True: "with disturbance", False: "noise-free"}.get(
                                    meta.get("noise"))) if p)
    title = (f"{name}: scenario {mpl_literal(str(meta.get('scenario', '(unnamed)')))}"
             + (f" ({run})" if run else ""))
    if curves is None:
        title += ("\nno paper curves: not the paper's reference, initial posture and "
                  "reference pose")
    elif _offset(trace):
        title += (f"\npaper curves drawn at t + {_offset(trace):g} s "
                  "(the scenario's figure_time_offset)")
    fig.suptitle(title)
    return fig, axes


def _decorate(ax: Axes, title: str, xlabel: str, ylabel: str, loc: str) -> None:
    ax.set_title(title, loc="left")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, lw=0.4, alpha=0.6)
    ax.legend(loc=loc, fontsize="small")


def _time_limits(ax: Axes, trace: Trace, curves: PaperCurves | None) -> None:
    """0 to the run's end; at least the paper's 60 s when the paper's curves are drawn."""
    end = float(np.nanmax(trace.t))
    ax.set_xlim(0.0, max(_T_END, end) if curves is not None else end)


def _sim(ax: Axes, t: np.ndarray, y: np.ndarray, *, label: str, color: str = "C0",
         ls: str = "-", style: dict = _SIM) -> None:
    ax.plot(t, y, color=color, ls=ls, label=label, **style)


def _offset(trace: Trace) -> float:
    """The run's figure time offset (s): figure time t is drawn at t + offset."""
    return float(trace.meta.get("figure_time_offset", 0.0) or 0.0)


def _paper(ax: Axes, curves: PaperCurves | None, column: str, *, label: str,
           offset: float = 0.0, color: str = "C3", marker: str = "o") -> None:
    """The digitized ``column``, figure time t drawn at t + ``offset`` (as compared)."""
    if curves is None:
        return
    t, y = curves.series(column)
    if t.size:
        ax.plot(t + offset, y, marker=marker, color=color, label=label, **_MARK)


#: A drawn curve whose label waits for the panel's final y range: (line, label, t, y of the
#: curve it may hide behind, its own t, its own y, what that curve is called).
_Pending = tuple


def _settle(ax: Axes, pending: list, *, span: float | None = None) -> None:
    """Label each pending curve, adding the coincidence note when it lies on its partner.

    ``span`` defaults to the panel's y range as drawn (so the test matches what a
    reader sees, paper markers included).
    """
    if span is None:
        lo, hi = ax.get_ylim()
        span = abs(hi - lo)
    for line, label, t, y, t_o, y_o, what in pending:
        line.set_label(_note(label, coincides(t, y, t_o, y_o, span=span), what))


def _other(ax: Axes, trace: Trace, other: Trace | None, label: str, signal: str,
           rows: tuple[int, ...], names: tuple[str, ...] = (), what: str = "DSC") -> list:
    """Draw rows of ``other.<signal>`` against time (or x1[1] against x1[0] for the path).

    Returns the pending labels for :func:`_settle` (the path is labelled at once,
    against the larger of the robot path's x and y ranges).
    """
    if other is None:
        return []
    if signal == "path":
        same = all(coincides(trace.t, trace.x1[k], other.t, other.x1[k],
                             span=_path_span(trace)) for k in (0, 1))
        ax.plot(other.x1[0], other.x1[1], label=_note(mpl_literal(label), same, what),
                ls=_OTHER_LS[0], **_OTHER)
        return []
    pending = []
    for i, name, ls in zip(rows, names or ("",), _OTHER_LS):
        y = getattr(other, signal)[i]
        text = mpl_literal(f"{label} ({name})" if name else label)
        (line,) = ax.plot(other.t, y, label=text, ls=ls, **_OTHER)
        pending.append((line, text, trace.t, getattr(trace, signal)[i], other.t, y,
                        what.format(name=name)))
    return pending


def _path_span(trace: Trace) -> float:
    """The larger of the x and y ranges of the robot path (the equal-aspect panel's scale)."""
    xy = trace.x1[:2]
    xy = xy[:, np.isfinite(xy).all(axis=0)]
    return float(np.max(np.ptp(xy, axis=1))) if xy.size else 1.0


def fig2(trace: Trace, *, paper="auto", scenario: Scenario | None = None,
         path: str | Path | None = None, other: Trace | None = None,
         other_label: str | None = None, backstepping: Trace | None = None) -> Figure:
    """Fig. 2: (a) x–y trajectory, (b) S11, (c) S12, (d) S̄13 against time.

    Parameters
    ----------
    trace
        The simulated run (``x1``, ``ref`` and ``S1`` are drawn).
    paper : "auto", PaperCurves or None
        Digitized curves to overlay (see :func:`resolve_paper`): by default the
        paper's, only when the run tracks the paper's reference from its initial posture
        and reference pose; drawn at t + ``trace.meta["figure_time_offset"]``.
    scenario
        The scenario of ``trace``, for ``paper="auto"`` (default: decided from the trace).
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
    >>> fig.axes[1].get_legend_handles_labels()[1]
    ['DSC (simulated)', 'backstepping (simulated, coincides with DSC)']
    """
    curves = resolve_paper(paper, trace, scenario)
    label = other_label or "other"
    fig, (a, b, c, d) = _new_figure(trace, "Fig. 2", curves)
    a.plot(trace.ref[0], trace.ref[1], color="k", ls=_DASHDOT, lw=1.0, zorder=3,
           label="reference path")
    a.plot(trace.x1[0], trace.x1[1], color="C0", label="robot (simulated)", **_SIM)
    a.plot(trace.x1[0, :1], trace.x1[1, :1], "o", color="C0", ms=5, zorder=6,
           label="robot start")
    a.plot(trace.ref[0, :1], trace.ref[1, :1], "x", color="k", ms=6, zorder=6,
           label="reference start")
    if curves is not None:
        a.plot(*curves.path, marker="o", color="C3", label="paper, digitized", **_MARK)
    _waypoints(a, scenario)
    _other(a, trace, other, label, "path", ())
    a.set_aspect("equal", adjustable="datalim")   # a circle is round
    _decorate(a, "(a) trajectory", "x (m)", "y (m)", "best")
    panels = ((b, "S11", "(b) tracking error S11", "S11 (m)", "upper right"),
              (c, "S12", "(c) tracking error S12", "S12 (m)", "lower right"),
              (d, "S13", "(d) tracking error S̄13", "S̄13 (rad)", "lower right"))
    for i, (ax, name, title, ylabel, loc) in enumerate(panels):
        _sim(ax, trace.t, trace.S1[i], label="DSC (simulated)")
        pending = []
        if backstepping is not None:
            (line,) = ax.plot(backstepping.t, backstepping.S1[i], color="C2", ls=_DASHDOT,
                              **_SECOND)
            pending.append((line, "backstepping (simulated)", trace.t, trace.S1[i],
                            backstepping.t, backstepping.S1[i], "DSC"))
        _paper(ax, curves, f"{name}_dsc", label="paper, digitized (DSC)",
               offset=_offset(trace))
        _paper(ax, curves, f"{name}_bs", label="paper, digitized (backstepping)",
               offset=_offset(trace), color="C2", marker="s")
        pending += _other(ax, trace, other, label, "S1", (i,))
        _time_limits(ax, trace, curves)
        _settle(ax, pending)
        _decorate(ax, title, "time t (s)", ylabel, loc)
    return _maybe_save(fig, path)


def _waypoints(ax: Axes, scenario: Scenario | None) -> None:
    """The waypoints a path reference was smoothed through (``reference.points``), if any."""
    points = getattr(getattr(scenario, "reference", None), "points", None)
    if points is None or not len(points):
        return
    xy = np.asarray(points, dtype=float).reshape(-1, 2).T
    ax.plot(xy[0], xy[1], "D", color="k", ms=5, mfc="none", mew=1.0, zorder=6,
            label="waypoints")


def _two_curves(ax: Axes, trace: Trace, other: Trace | None, curves: PaperCurves | None, *,
                signal: str, rows: tuple[int, int], names: tuple[str, str],
                columns: tuple[str, str], label: str, span: float | None = None) -> None:
    """Solid first / dash-dot second signal, both digitized curves, optional other.

    ``other``'s curves are labelled against ``span`` (default: the panel's y range).
    """
    y = getattr(trace, signal)
    _sim(ax, trace.t, y[rows[0]], label=f"{names[0]} (simulated)")
    _sim(ax, trace.t, y[rows[1]], label=f"{names[1]} (simulated)", color="C1", ls=_DASHDOT,
         style=_SECOND)
    _paper(ax, curves, columns[0], label=f"paper, digitized ({names[0]})",
           offset=_offset(trace))
    _paper(ax, curves, columns[1], label=f"paper, digitized ({names[1]})",
           offset=_offset(trace), color="C4", marker="s")
    pending = _other(ax, trace, other, label, signal, rows, names, what="the simulated {name}")
    _time_limits(ax, trace, curves)
    _settle(ax, pending, span=span)


#: y labels of Fig. 3 (b)–(d): a1 = 1/r, a2 = R/r, a3 = ‖W1‖², a4 = ‖W2‖² (W of (19), (20)).
_AHAT_LABELS = ("â1 (1/m), â2 (1)", "â3, estimate of ‖W1‖² (SI)", "â4, estimate of ‖W2‖² (SI)")


def fig3(trace: Trace, *, paper="auto", scenario: Scenario | None = None,
         path: str | Path | None = None, other: Trace | None = None,
         other_label: str | None = None) -> Figure:
    """Fig. 3: (a) u1, u2, (b) â1, â2, (c) â3, (d) â4 against time.

    Parameters
    ----------
    trace
        The simulated run (``u`` and ``ahat`` are drawn).
    paper, scenario, path, other, other_label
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
    curves = resolve_paper(paper, trace, scenario)
    label = other_label or "other"
    fig, (a, b, c, d) = _new_figure(trace, "Fig. 3", curves)
    _two_curves(a, trace, other, curves, signal="u", rows=(0, 1), names=("u1", "u2"),
                columns=("u1", "u2"), label=label, span=_U_LIM[1] - _U_LIM[0])
    _voltage_limits(a, scenario)
    _decorate(a, "(a) control inputs", "time t (s)", "u1, u2 (V)", "lower right")
    _clip_voltage(a, trace)
    _two_curves(b, trace, other, curves, signal="ahat", rows=(0, 1), names=("â1", "â2"),
                columns=("a1hat", "a2hat"), label=label)
    _decorate(b, "(b) estimates â1, â2", "time t (s)", _AHAT_LABELS[0], "center right")
    for ax, i, loc in ((c, 2, "upper left"), (d, 3, "center right")):
        name = f"â{i + 1}"
        _sim(ax, trace.t, trace.ahat[i], label=f"{name} (simulated)")
        _paper(ax, curves, f"a{i + 1}hat", label=f"paper, digitized ({name})",
               offset=_offset(trace))
        pending = _other(ax, trace, other, label, "ahat", (i,), what=f"the simulated {name}")
        _time_limits(ax, trace, curves)
        _settle(ax, pending)
        _decorate(ax, f"({'cd'[i - 2]}) estimate {name}", "time t (s)", _AHAT_LABELS[i - 1],
                  loc)
    fmt = ScalarFormatter(useMathText=True)
    fmt.set_powerlimits((0, 0))  # always "×10⁻⁵" style, as in the paper
    d.yaxis.set_major_formatter(fmt)
    return _maybe_save(fig, path)


def _voltage_limits(ax: Axes, scenario: Scenario | None) -> None:
    """The scenario's ``actuator.u_max`` as dashed lines (none without limits)."""
    u_max = getattr(getattr(scenario, "actuator", None), "u_max", None)
    if u_max is None:
        return
    for limit in sorted(set(u_max)):
        for sign in (1, -1):
            ax.axhline(sign * limit, color="k", ls="--", lw=0.9,
                       label=f"u_max = ±{limit:g} V" if sign == 1 else None)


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


def save_figures(trace: Trace, out_dir: str | Path, *, paper="auto",
                 scenario: Scenario | None = None, other: Trace | None = None,
                 other_label: str | None = None,
                 backstepping: Trace | None = None) -> dict[str, Path]:
    """Write ``fig2.png`` and ``fig3.png`` of ``trace`` into ``out_dir`` (created if needed).

    Parameters
    ----------
    trace
        The simulated run.
    out_dir
        Output folder.
    paper, scenario, other, other_label, backstepping
        As for :func:`fig2` (``backstepping`` is drawn in Fig. 2 only).  The
        overlay is decided once, for both figures.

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
    curves = resolve_paper(paper, trace, scenario)
    out = {}
    out["fig2"] = out_dir / "fig2.png"
    fig2(trace, paper=curves, scenario=scenario, path=out["fig2"], other=other,
         other_label=other_label, backstepping=backstepping)
    out["fig3"] = out_dir / "fig3.png"
    fig3(trace, paper=curves, scenario=scenario, path=out["fig3"], other=other,
         other_label=other_label)
    return out
