"""The paper's Fig. 2 and Fig. 3 as digitized curves, and a simulation's distance to them.

The curves ship with the package in ``data/`` (see ``data/README.md`` for how they
were read, the column meanings and the reading uncertainty).  :func:`paper_curves`
loads them once; :func:`compare` interpolates a :class:`~dsclab.verify.sim.trace.Trace`
at the digitized times and reports, per panel, how far the simulation is from the
paper next to how precisely the paper could be read (:data:`UNCERTAINTY`), their ratio, and a flag for every panel
whose rms difference exceeds :data:`FLAG_RATIO` times the reading uncertainty.
:func:`compares_with_paper` says whether a scenario (or a trace) can be compared
with these curves at all: it must track the paper's reference from the paper's
initial posture and reference pose.

Differences are *simulation minus paper*.

Examples
--------
>>> c = paper_curves()
>>> c.t.size, float(c.t[-1]), c.path.shape
(121, 60.0, (2, 80))
>>> float(np.nanmax(c.fig2['S11_dsc']))
0.7115
"""

from __future__ import annotations

import csv
import functools
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

import numpy as np

from ...design.scenario import Scenario
from ..sim.trace import Trace

__all__ = ["PaperCurves", "PanelDiff", "Comparison", "paper_curves", "compare",
           "compares_with_paper", "nearest_on_polyline", "UNCERTAINTY", "DATA_DIR",
           "FLAG_RATIO", "PAPER_HORIZON"]

#: Folder of the shipped CSV files and their README.
DATA_DIR = Path(__file__).parent / "data"

#: Typical 2-sigma reading error per digitized column, in data units
#: (the "typical" column of the table in ``data/README.md``).  ``path_x`` and
#: ``path_y`` are the two coordinates of the Fig. 2(a) path.
UNCERTAINTY: Mapping[str, float] = MappingProxyType({
    "S11_dsc": 0.002, "S11_bs": 0.005, "S12_dsc": 0.002, "S13_dsc": 0.004,
    "u1": 0.1, "u2": 0.16, "a1hat": 0.03, "a2hat": 0.06, "a3hat": 0.00012,
    "a4hat": 0.02e-5, "path_x": 0.05, "path_y": 0.015,
})

#: A panel is flagged when its rms difference to the paper exceeds this many times its
#: reading uncertainty (:attr:`PanelDiff.flagged`).  3 is well past what reading alone
#: explains: the uncertainty is a 2-sigma bound, so 3x is a 6-sigma reading error.
FLAG_RATIO = 3.0

#: The time span of the paper's Fig. 2 and Fig. 3 (s); :func:`compares_with_paper`
#: compares reference schedules over it.
PAPER_HORIZON = 60.0

#: Digitized column → (figure, trace signal, row) for the columns a simulation has.
_PAIRS = {
    "S11_dsc": ("fig2", "S1", 0), "S12_dsc": ("fig2", "S1", 1), "S13_dsc": ("fig2", "S1", 2),
    "u1": ("fig3", "u", 0), "u2": ("fig3", "u", 1),
    "a1hat": ("fig3", "ahat", 0), "a2hat": ("fig3", "ahat", 1),
    "a3hat": ("fig3", "ahat", 2), "a4hat": ("fig3", "ahat", 3),
}


def _read_csv(name: str) -> dict[str, np.ndarray]:
    """Columns of ``data/<name>`` as read-only float arrays; an empty cell is NaN."""
    with open(DATA_DIR / name, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    out = {}
    for j, col in enumerate(header):
        arr = np.array([float(r[j]) if r[j].strip() else np.nan for r in body])
        arr.setflags(write=False)
        out[col] = arr
    return out


@dataclass(frozen=True)
class PaperCurves:
    """The digitized curves of Fig. 2 and Fig. 3 (read-only; NaN marks a blank cell).

    Attributes
    ----------
    t : ndarray, shape (121,)
        The common time grid 0, 0.5, ..., 60 s.
    fig2 : mapping of str to ndarray
        ``S11_dsc, S11_bs, S12_dsc, S12_bs, S13_dsc, S13_bs`` on ``t`` (m; S13 is
        S̄13 as plotted).
    fig3 : mapping of str to ndarray
        ``u1, u2`` (V) and ``a1hat .. a4hat`` on ``t`` (``a4hat`` in absolute units).
    path : ndarray, shape (2, 80)
        x, y (m) of the robot path of Fig. 2(a), equally spaced in drawn arc length.

    Examples
    --------
    >>> c = paper_curves()
    >>> sorted(c.fig3)
    ['a1hat', 'a2hat', 'a3hat', 'a4hat', 'u1', 'u2']
    >>> t, y = c.series('a1hat'); float(t[-1]), float(y[-1])
    (60.0, 9.818)
    """

    t: np.ndarray
    fig2: Mapping[str, np.ndarray]
    fig3: Mapping[str, np.ndarray]
    path: np.ndarray

    def column(self, name: str) -> np.ndarray:
        """The column ``name`` of either figure (NaN where blank).

        Examples
        --------
        >>> bool(np.isnan(paper_curves().column('S12_bs')).all())
        True
        """
        for table in (self.fig2, self.fig3):
            if name in table:
                return table[name]
        raise KeyError(f"no digitized column {name!r}; have {sorted({**self.fig2, **self.fig3})}")

    def series(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(t, values) of column ``name`` with the blank cells left out.

        Examples
        --------
        >>> t, y = paper_curves().series('S11_bs'); float(t[0]), t.size
        (5.0, 40)
        """
        y = self.column(name)
        keep = ~np.isnan(y)
        return self.t[keep], y[keep]


@functools.cache
def paper_curves() -> PaperCurves:
    """The shipped digitized curves (loaded once, then cached).

    Examples
    --------
    >>> paper_curves() is paper_curves()
    True
    """
    f2, f3, p = _read_csv("fig2_digitized.csv"), _read_csv("fig3_digitized.csv"), \
        _read_csv("fig2a_path.csv")
    t = f2.pop("t")
    t3 = f3.pop("t")
    if not np.array_equal(t, t3):
        raise ValueError("fig2_digitized.csv and fig3_digitized.csv have different t grids")
    path = np.vstack([p["x"], p["y"]])
    path.setflags(write=False)
    return PaperCurves(t=t, fig2=MappingProxyType(f2), fig3=MappingProxyType(f3), path=path)


@dataclass(frozen=True)
class PanelDiff:
    """Distance between one simulated signal and its digitized curve.

    Attributes
    ----------
    panel : str
        Digitized column (``'S11_dsc'``, ``'u1'``, ..., or ``'path'``).
    n : int
        Number of digitized points compared.
    rms_diff, max_diff, mean_diff : float
        rms, max and mean of (simulation - paper); ``max_diff`` is the largest
        absolute value.  For ``'path'``: distances to the simulated path (>= 0).
    at : float
        Where ``max_diff`` occurs: t (s), or x (m) for the path (see ``at_axis``).
    at_axis : str
        ``'t'`` or ``'x'``.
    paper_rms : float
        rms of the digitized values themselves (scale of the curve; NaN for the path).
    uncertainty : float
        Typical 2-sigma reading error (:data:`UNCERTAINTY`; for the path the
        length of the (x, y) error vector).
    sim_rms : float
        rms of the simulated values at the same points (NaN for the path, or
        when not given).

    Examples
    --------
    >>> r = PanelDiff('a4hat', 120, 6.4e-5, 6.5e-5, -6.4e-5, 60.0, 't', 6.7e-5, 2e-7,
    ...               sim_rms=3.3e-6)
    >>> round(r.ratio), r.flagged, r.direction, round(r.scale_ratio, 3)
    (320, True, 'low', 0.049)
    """

    panel: str
    n: int
    rms_diff: float
    max_diff: float
    mean_diff: float
    at: float
    at_axis: str
    paper_rms: float
    uncertainty: float
    sim_rms: float = math.nan

    @property
    def ratio(self) -> float:
        """rms difference / reading uncertainty (NaN when nothing was compared)."""
        return self.rms_diff / self.uncertainty if self.uncertainty > 0 else math.nan

    @property
    def flagged(self) -> bool:
        """Whether :attr:`ratio` exceeds :data:`FLAG_RATIO` (False when NaN)."""
        return bool(self.ratio > FLAG_RATIO)

    @property
    def direction(self) -> str:
        """``'low'`` / ``'high'`` when the simulation is mostly below / above the paper.

        "Mostly" means the mean difference is more than half the rms difference
        (of one sign over most of the panel); ``'both signs'`` otherwise; ``''``
        for the path (distances have no sign) and when nothing was compared.
        """
        if self.at_axis != "t" or not math.isfinite(self.mean_diff) or self.n == 0:
            return ""
        if self.mean_diff < -0.5 * self.rms_diff:
            return "low"
        if self.mean_diff > 0.5 * self.rms_diff:
            return "high"
        return "both signs"

    @property
    def scale_ratio(self) -> float:
        """rms of the simulation / rms of the paper over the compared points (NaN if unknown)."""
        if not (math.isfinite(self.sim_rms) and math.isfinite(self.paper_rms)) \
                or self.paper_rms == 0:
            return math.nan
        return self.sim_rms / self.paper_rms

    def flag_text(self) -> str:
        """``''``, or ``'> 3x'`` followed by the :attr:`direction` when flagged."""
        if not self.flagged:
            return ""
        d = self.direction
        return f"> {FLAG_RATIO:g}x" + (f" {d}" if d in ("low", "high") else "")


_HEADER = ("panel", "n", "rms diff", "max diff @ t", "paper rms", "reading unc.", "rms/unc.",
           "flag")
#: Derived :class:`PanelDiff` values written by :meth:`Comparison.to_dict` beside its fields.
_DERIVED = ("ratio", "flagged", "direction", "scale_ratio")


def _fmt(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{v:.3g}"


def _times(v: float) -> str:
    """A ratio as '16x', '0.05x' (2 significant digits)."""
    return f"{v:.2g}x" if v < 100 else f"{v:.0f}x"


@dataclass(frozen=True)
class Comparison:
    """Per-panel differences between a simulation and the paper (see :func:`compare`).

    Examples
    --------
    >>> c = Comparison(rows=[PanelDiff('u1', 3, 0.5, 1.0, 0.2, 4.5, 't', 5.0, 0.1)])
    >>> print(c.to_text())
    panel  n  rms diff  max diff @ t  paper rms  reading unc.  rms/unc.  flag
    u1     3       0.5     1 @ t=4.5          5           0.1         5  > 3x
    1 of 1 panel differs from the paper by more than 3x the reading uncertainty: u1 5x.
    >>> c.row('u1').rms_diff, [r.panel for r in c.flagged()]
    (0.5, ['u1'])
    """

    rows: list[PanelDiff]

    def row(self, panel: str) -> PanelDiff:
        """The row of ``panel``."""
        for r in self.rows:
            if r.panel == panel:
                return r
        raise KeyError(panel)

    def flagged(self) -> list[PanelDiff]:
        """The rows whose rms difference exceeds :data:`FLAG_RATIO` x the reading uncertainty."""
        return [r for r in self.rows if r.flagged]

    def summary_line(self) -> str:
        """One line: how many compared panels are flagged, which, by how much, low or high.

        A panel with no digitized point inside the run is not counted (and is
        named at the end).  A flagged panel whose simulation is mostly low or
        high says so, with the ratio of the simulation's rms to the paper's.

        Examples
        --------
        >>> rows = [PanelDiff('a4hat', 120, 6.4e-5, 6.5e-5, -6.4e-5, 60.0, 't', 6.7e-5, 2e-7,
        ...                   sim_rms=3.3e-6),
        ...         PanelDiff('u1', 120, 0.2, 0.7, 0.0, 4.0, 't', 5.0, 0.1)]
        >>> Comparison(rows=rows).summary_line()
        "1 of 2 panels differ from the paper by more than 3x the reading uncertainty: a4hat 320x (low, the simulation's rms is 0.049x the paper's, about 20x low)."
        """
        done = [r for r in self.rows if r.n > 0]
        bad = [r for r in done if r.flagged]
        verb = "differs" if len(done) == 1 and len(bad) <= 1 else "differ"
        head = (f"{len(bad)} of {len(done)} panel{'s' if len(done) != 1 else ''} {verb} from "
                f"the paper by more than {FLAG_RATIO:g}x the reading uncertainty")
        parts = []
        for r in bad:
            text = f"{r.panel} {_times(r.ratio)}"
            if r.direction in ("low", "high"):
                scale = r.scale_ratio
                if not math.isfinite(scale):
                    text += f" ({r.direction})"
                else:
                    text += f" ({r.direction}, the simulation's rms is {scale:.2g}x the paper's"
                    text += f", about {1 / scale:.2g}x low)" if scale < 0.5 else \
                        (f", about {scale:.2g}x high)" if scale > 2 else ")")
            parts.append(text)
        line = head + (": " + ", ".join(parts) if parts else "") + "."
        skipped = [r.panel for r in self.rows if r.n == 0]
        if skipped:
            line += f" Not compared (no digitized point in the run): {', '.join(skipped)}."
        return line

    def to_dict(self) -> dict[str, dict]:
        """panel → fields of its :class:`PanelDiff` and its derived ``ratio``, ``flagged``,
        ``direction``, ``scale_ratio``, JSON-ready (NaN becomes None).

        Examples
        --------
        >>> d = Comparison(rows=[PanelDiff('path', 2, 0.1, 0.2, 0.1, 3.0, 'x', math.nan, 0.05)])
        >>> d.to_dict()['path']['paper_rms'] is None, d.to_dict()['path']['at']
        (True, 3.0)
        >>> d.to_dict()['path']['ratio'], d.to_dict()['path']['flagged']
        (2.0, False)
        """
        def clean(v):
            return None if isinstance(v, float) and not math.isfinite(v) else v
        return {r.panel: {k: clean(v) for k, v in
                          [*asdict(r).items(), *((k, getattr(r, k)) for k in _DERIVED)]
                          if k != "panel"}
                for r in self.rows}

    def to_text(self, *, summary: bool = True) -> str:
        """An aligned plain-text table (a header line, one line per panel), then
        :meth:`summary_line` unless ``summary`` is False."""
        mx = [_fmt(r.max_diff) for r in self.rows]
        at = [f"{r.at_axis}={_fmt(r.at)}" for r in self.rows]
        wm, wa = (max(map(len, c), default=0) for c in (mx, at))
        cells = [_HEADER] + [
            (r.panel, str(r.n), _fmt(r.rms_diff), f"{m:>{wm}} @ {a:<{wa}}", _fmt(r.paper_rms),
             _fmt(r.uncertainty), _fmt(r.ratio), r.flag_text())
            for r, m, a in zip(self.rows, mx, at)]
        widths = [max(len(c[j]) for c in cells) for j in range(len(_HEADER))]
        lines = ["  ".join(c.ljust(w) if j in (0, len(_HEADER) - 1) else c.rjust(w)
                           for j, (c, w) in enumerate(zip(row, widths))).rstrip()
                 for row in cells]
        if summary:
            lines.append(self.summary_line())
        return "\n".join(lines)


def _panel_diff(panel: str, t: np.ndarray, sim: np.ndarray, paper: np.ndarray) -> PanelDiff:
    if t.size == 0:  # the run does not reach any digitized point
        return PanelDiff(panel, 0, math.nan, math.nan, math.nan, math.nan, "t", math.nan,
                         UNCERTAINTY[panel])
    d = sim - paper
    k = int(np.argmax(np.abs(d)))
    return PanelDiff(panel=panel, n=int(d.size), rms_diff=float(np.sqrt(np.mean(d**2))),
                     max_diff=float(abs(d[k])), mean_diff=float(np.mean(d)), at=float(t[k]),
                     at_axis="t", paper_rms=float(np.sqrt(np.mean(paper**2))),
                     uncertainty=UNCERTAINTY[panel], sim_rms=float(np.sqrt(np.mean(sim**2))))


def nearest_on_polyline(points: np.ndarray, line: np.ndarray):
    """For each column of ``points`` (2, M): its distance to the polyline ``line`` (2, N), the
    index k of the nearest segment and the position s ∈ [0, 1] of the nearest point on it.

    Examples
    --------
    >>> d, k, s = nearest_on_polyline(np.array([[0.5], [1.0]]), np.array([[0.0, 1.0], [0.0, 0.0]]))
    >>> float(d[0]), int(k[0]), float(s[0])
    (1.0, 0, 0.5)
    """
    a, seg = line[:, :-1], np.diff(line, axis=1)
    len2 = np.maximum(np.sum(seg**2, axis=0), np.finfo(float).tiny)
    dist = np.empty(points.shape[1])
    index = np.empty(points.shape[1], dtype=np.int64)
    where = np.empty(points.shape[1])
    for i, p in enumerate(points.T):
        s = np.clip(np.sum((p[:, None] - a) * seg, axis=0) / len2, 0.0, 1.0)
        d2 = np.sum((a + s * seg - p[:, None])**2, axis=0)
        k = int(np.argmin(d2))
        dist[i], index[i], where[i] = np.sqrt(d2[k]), k, s[k]
    return dist, index, where


def _distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Distance from each column of ``points`` (2, M) to the polyline ``line`` (2, N)."""
    return nearest_on_polyline(points, line)[0]


def _path_diff(trace: Trace, curves: PaperCurves) -> PanelDiff:
    line = trace.x1[:2]
    line = line[:, np.isfinite(line).all(axis=0)]
    unc = math.hypot(UNCERTAINTY["path_x"], UNCERTAINTY["path_y"])
    if line.shape[1] == 0:  # no simulated path (e.g. a partly filled trace)
        return PanelDiff("path", 0, math.nan, math.nan, math.nan, math.nan, "x", math.nan, unc)
    if line.shape[1] == 1:
        line = np.hstack([line, line])
    dist = _distance_to_polyline(curves.path, line)
    k = int(np.argmax(dist))
    return PanelDiff(panel="path", n=int(dist.size), rms_diff=float(np.sqrt(np.mean(dist**2))),
                     max_diff=float(dist[k]), mean_diff=float(np.mean(dist)),
                     at=float(curves.path[0, k]), at_axis="x", paper_rms=math.nan,
                     uncertainty=unc)


def compare(trace: Trace, curves: PaperCurves | None = None, *,
            controller: str = "dsc", time_offset: float | None = None) -> Comparison:
    """Differences between ``trace`` and the digitized paper curves, panel by panel.

    For each digitized column the simulation has (S11, S12, S̄13 of Fig. 2 (DSC),
    u1, u2 and â1..â4 of Fig. 3) the trace is linearly interpolated at the digitized
    times t_k shifted by the time offset, t_k + ``time_offset``, for the t_k that
    have a value and whose shifted time lies inside the run.  For the Fig. 2(a)
    path the distance from each digitized point to the nearest point of the
    simulated path (x1[0], x1[1], as a polyline) is used (a path has no time
    axis: it is not shifted).

    Parameters
    ----------
    trace
        A simulated run.
    curves
        The digitized curves; default :func:`paper_curves`.
    controller
        ``"dsc"`` (every panel) or ``"backstepping"``: only the dash-dot
        backstepping curves of Fig. 2(b)–(d) that were digitized (S11).
    time_offset
        Time of the simulation minus the time of the figures at the same point
        (s); default ``trace.meta["figure_time_offset"]`` (the scenario's
        ``figure_time_offset``, copied by ``simulate``), 0 when absent.  Each
        :attr:`PanelDiff.at` stays in figure time.

    Returns
    -------
    Comparison
        One :class:`PanelDiff` per panel, the path last.

    Raises
    ------
    ValueError
        For an unknown ``controller`` or a time offset that is not a finite number.

    Examples
    --------
    A trace that *is* the paper's S11 curve plus 0.01 m:

    >>> c = paper_curves()
    >>> tr = Trace.empty(c.t.size); tr.t[:] = c.t
    >>> t, y = c.series('S11_dsc')
    >>> tr.S1[0] = np.interp(c.t, t, y) + 0.01
    >>> d = compare(tr).row('S11_dsc')
    >>> d.n, round(d.rms_diff, 12), round(d.mean_diff, 12)
    (120, 0.01, 0.01)

    With the simulation half a second ahead of the figure, the last digitized point
    (t = 60 s, compared at 60.5 s) falls after the run:

    >>> compare(tr, time_offset=0.5).row('S11_dsc').n
    119
    """
    curves = paper_curves() if curves is None else curves
    if controller not in ("dsc", "backstepping"):
        raise ValueError(f"controller: expected 'dsc' or 'backstepping', got {controller!r}")
    if time_offset is None:
        time_offset = (getattr(trace, "meta", None) or {}).get("figure_time_offset", 0.0)
    if isinstance(time_offset, bool) or not isinstance(time_offset, (int, float)) \
            or not math.isfinite(time_offset):
        raise ValueError(f"time_offset: expected a finite number of seconds, got {time_offset!r}")
    offset = float(time_offset)
    pairs = _PAIRS
    if controller == "backstepping":
        pairs = {k.replace("_dsc", "_bs"): v for k, v in _PAIRS.items() if k.endswith("_dsc")}
        pairs = {k: v for k, v in pairs.items() if np.isfinite(curves.fig2[k]).any()}
    rows = []
    for panel, (fig, signal, i) in pairs.items():
        paper = getattr(curves, fig)[panel]
        shifted = curves.t + offset
        keep = ~np.isnan(paper) & (shifted >= trace.t[0]) & (shifted <= trace.t[-1])
        t = curves.t[keep]
        sim = np.interp(shifted[keep], trace.t, getattr(trace, signal)[i])
        rows.append(_panel_diff(panel, t, sim, paper[keep]))
    if controller == "dsc":
        rows.append(_path_diff(trace, curves))
    return Comparison(rows=rows)


# --- which runs the digitized curves belong to --------------------------------------------

#: Tolerances of :func:`compares_with_paper`: initial poses and reference velocities equal
#: to the paper's up to rounding (a hand-written 1.5708 for π/2 is *not* the paper's state,
#: but the float noise of a compiled reference is).
_MATCH_RTOL, _MATCH_ATOL = 1e-9, 1e-9
_MATCH_POINTS = 1201   # sample times of the reference schedules over the paper's horizon


@functools.cache
def _paper_scenario() -> Scenario:
    return Scenario.paper()


def _initial_vector(ini) -> np.ndarray:
    """What must equal the paper's at t = 0: robot posture and reference pose."""
    return np.concatenate([ini.robot, ini.reference]).astype(float)


def _close(a, b) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and bool(np.all(np.isfinite(a))) and bool(
        np.allclose(a, b, rtol=_MATCH_RTOL, atol=_MATCH_ATOL))


def _paper_velocities(t: np.ndarray) -> np.ndarray:
    """(v_r, ω_r) of the paper's schedule at the times ``t``, shape (2, len(t))."""
    ref = _paper_scenario().reference
    return np.array([ref.evaluate(float(x))[:2] for x in t]).T.reshape(2, -1)


def compares_with_paper(run: Scenario | Trace) -> bool:
    """Whether ``run`` tracks the paper's reference from the paper's initial poses.

    Only then are the digitized curves of Fig. 2 and Fig. 3 a meaningful
    comparison (the figures draw them, :func:`compare` is worth reading).  The
    test is on the data, never on the name: the robot posture and the reference
    pose at t = 0 and the reference velocities v_r, ω_r over the paper's
    :data:`PAPER_HORIZON` (or the run's duration when shorter) must equal those
    of the packaged ``paper`` scenario.  Everything else may differ: the gains,
    physical parameters, disturbance, integrator, step, controller, adaptation
    law, and the initial values the paper does not print or that a fit infers
    (wheel velocities z(0), currents ia(0), â(0), the filter states x2f(0),
    x3f(0), the figure time offset), so a gain study, the backstepping baseline
    and a scenario fitted to the figures (``paper-fitted``) still compare.

    Parameters
    ----------
    run
        A :class:`~dsclab.design.scenario.Scenario`, or a
        :class:`~dsclab.verify.sim.trace.Trace` (its first samples of ``x1`` and
        ``ref`` (x_r, y_r, θ_r) and its ``ref`` rows v_r, ω_r are used).

    Returns
    -------
    bool

    Examples
    --------
    >>> from dsclab.design.schedule import Schedule
    >>> paper = Scenario.load('paper')
    >>> compares_with_paper(paper), compares_with_paper(paper.with_noise(False))
    (True, True)
    >>> circle = paper.replace(name='paper', reference=Schedule.from_list(
    ...     [{'t_start': 0, 't_end': 60, 'v_offset': 0.5, 'omega_offset': 0.1}]))
    >>> compares_with_paper(circle)   # named "paper", but another reference
    False
    >>> import dataclasses
    >>> moved = dataclasses.replace(paper.initial, ahat=(1.0, 1.0, 0.0, 0.0), x3f=(0.0, 0.0))
    >>> compares_with_paper(paper.replace(initial=moved))   # initial values a fit may infer
    True
    """
    paper = _paper_scenario()
    # duck-typed (not isinstance), so a module imported under a second name still works
    if hasattr(run, "initial") and hasattr(run, "reference"):
        if not _close(_initial_vector(run.initial), _initial_vector(paper.initial)):
            return False
        end = min(PAPER_HORIZON, run.simulation.duration)
        t = np.linspace(0.0, end, _MATCH_POINTS)
        mine = np.array([run.reference.evaluate(float(x))[:2] for x in t]).T
        return _close(mine, _paper_velocities(t))
    if not all(hasattr(run, k) for k in ("t", "x1", "ref")):
        raise TypeError(f"expected a Scenario or a Trace, got {type(run).__name__}")
    if run.n == 0:
        return False
    first = np.concatenate([run.x1[:, 0], run.ref[:3, 0]])
    if not _close(first, _initial_vector(paper.initial)):
        return False
    keep = np.flatnonzero(np.isfinite(run.t) & (run.t <= PAPER_HORIZON + 1e-9))
    keep = keep[np.unique(np.linspace(0, keep.size - 1, min(keep.size, _MATCH_POINTS))
                          .round().astype(int))]
    return _close(run.ref[3:5, keep], _paper_velocities(run.t[keep]))
