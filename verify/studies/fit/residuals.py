"""The fit's residuals: every digitized panel of Fig. 2 and Fig. 3, weighted by its reading uncertainty.

For a time panel p with n_p digitized points (blank cells left out) and
reading uncertainty u_p (:data:`~dsclab.verify.studies.paper_data.UNCERTAINTY`),
the residuals are (sim(t_i + offset) − paper(t_i)) / (u_p·√n_p), so that the sum
of their squares over the panel is (rms_p / u_p)², the ratio
:func:`~dsclab.verify.studies.paper_data.compare` reports.  The path of Fig. 2(a)
contributes the distance from each of its 80 digitized points to the simulated
polyline, divided by u_path·√80, the same definition as ``compare``'s path row
(the polyline here is the path sampled every 0.1 s, which is within 2 mm of the
full trace on the paper's curvature).  The cost ‖r‖² is therefore the sum over
panels of (rms/u)², and :func:`mean_square_ratio` is its mean over panels, the
figure the issue's target is stated in.  Released parameters add their prior
rows (:meth:`~dsclab.verify.studies.fit.parameters.ParameterSet.prior_rows`).

Examples
--------
>>> panels = Panels.paper()
>>> panels.names[:3], panels.names[-1], panels.sample_times.size
(('S11_dsc', 'S12_dsc', 'S13_dsc'), 'path', 120)
>>> [panels.count(n) for n in ('S11_dsc', 'u2', 'path')]
[120, 68, 80]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..paper_data import UNCERTAINTY, PaperCurves, nearest_on_polyline, paper_curves
from .model import SIGNALS, SampledRun

__all__ = ["Panels", "Residuals", "mean_square_ratio", "PATH_UNCERTAINTY"]

#: Length of the (x, y) reading-error vector of the path (as in ``compare``).
PATH_UNCERTAINTY = float(np.hypot(UNCERTAINTY["path_x"], UNCERTAINTY["path_y"]))


@dataclass(frozen=True)
class Residuals:
    """Residual vector, its Jacobian and the per-panel ratios at one θ.

    Attributes
    ----------
    r : ndarray
        Weighted residuals (panels, then prior rows).
    J : ndarray or None
        ∂r/∂θ.
    ratios : dict
        panel → rms/uncertainty.
    finite : bool
        False when the run diverged (``r`` is then large and constant).
    """

    r: np.ndarray
    J: np.ndarray | None
    ratios: dict
    finite: bool

    @property
    def cost(self) -> float:
        """‖r‖²."""
        return float(self.r @ self.r)


def mean_square_ratio(ratios: dict) -> float:
    """Mean over panels of (rms / reading uncertainty)².

    Examples
    --------
    >>> mean_square_ratio({'a': 3.0, 'b': 1.0})
    5.0
    """
    return float(np.mean([v * v for v in ratios.values()]))


@dataclass(frozen=True)
class Panels:
    """The digitized data the fit compares with, on the figures' time grid.

    Attributes
    ----------
    sample_times : ndarray
        Figure times with at least one digitized value (0.5 … 60 s; t = 0 is blank).
    digitized : ndarray, shape (n_samples, 9)
        Digitized values per :data:`~dsclab.verify.studies.fit.model.SIGNALS` column (NaN blank).
    path : ndarray, shape (2, 80)
    """

    sample_times: np.ndarray
    digitized: np.ndarray
    path: np.ndarray

    @classmethod
    def paper(cls, curves: PaperCurves | None = None, *, until: float | None = None) -> "Panels":
        """The shipped curves (optionally only the points up to ``until`` seconds).

        With ``until``, the path keeps the digitized points whose nearest simulated
        point can be reached by then: the points up to the arc length the paper's
        path has at that time is not known, so the path is dropped unless ``until`` is
        at least the figures' 60 s.
        """
        c = paper_curves() if curves is None else curves
        cols = np.column_stack([c.column(name) for name, _, _ in SIGNALS])
        keep = ~np.isnan(cols).all(axis=1)
        if until is not None:
            keep &= c.t <= until + 1e-9
        path = c.path if until is None or until >= 60.0 - 1e-9 else np.zeros((2, 0))
        return cls(c.t[keep], cols[keep], path)

    @property
    def names(self) -> tuple[str, ...]:
        return (*(n for n, _, _ in SIGNALS), *(("path",) if self.path.shape[1] else ()))

    def count(self, name: str) -> int:
        """Digitized points of panel ``name``."""
        if name == "path":
            return int(self.path.shape[1])
        i = [n for n, _, _ in SIGNALS].index(name)
        return int(np.sum(~np.isnan(self.digitized[:, i])))

    def residuals(self, run: SampledRun, *, prior=None) -> Residuals:
        """Weighted residuals of ``run`` (sampled at ``sample_times + offset``).

        ``prior`` is ``(r, J)`` of the prior rows, appended as they are.
        """
        sens = run.grad is not None
        if not run.finite:
            n = sum(self.count(p) for p in self.names)
            big = np.full(n, 1e6)
            n_theta = 0 if not sens else run.grad.shape[2]
            extra = 0 if prior is None else prior[0].size
            return Residuals(np.r_[big, np.zeros(extra)],
                             np.zeros((n + extra, n_theta)) if sens else None,
                             {p: float("inf") for p in self.names}, False)
        rs, Js, ratios = [], [], {}
        for i, (name, _, _) in enumerate(SIGNALS):
            ok = ~np.isnan(self.digitized[:, i])
            w = 1.0 / (UNCERTAINTY[name] * np.sqrt(ok.sum()))
            d = (run.values[ok, i] - self.digitized[ok, i]) * w
            rs.append(d)
            ratios[name] = float(np.sqrt(d @ d))
            if sens:
                Js.append(run.grad[ok, i, :] * w)
        if self.path.shape[1]:
            d, J = _path_residuals(self.path, run.xy, run.dxy)
            w = 1.0 / (PATH_UNCERTAINTY * np.sqrt(self.path.shape[1]))
            rs.append(d * w)
            ratios["path"] = float(np.sqrt(np.mean(d * d)) / PATH_UNCERTAINTY)
            if sens:
                Js.append(J * w)
        if prior is not None:
            rs.append(prior[0])
            if sens:
                Js.append(prior[1])
        return Residuals(np.concatenate(rs), np.vstack(Js) if sens else None, ratios, True)


def _path_residuals(points: np.ndarray, line: np.ndarray, dline):
    """Distances of ``points`` (2, M) to the polyline ``line`` (2, N), and their Jacobian.

    The derivative moves the nearest point of the nearest segment with the two
    vertices that span it (the projection parameter s is held: its derivative is
    orthogonal to the distance direction and drops out).
    """
    keep = np.isfinite(line).all(axis=0)
    line = line[:, keep]
    d, k, s = nearest_on_polyline(points, line)
    if dline is None:
        return d, None
    dline = dline[:, keep, :]
    J = np.zeros((points.shape[1], dline.shape[2]))
    for i, p in enumerate(points.T):
        if d[i] > 0:
            a, b = line[:, k[i]], line[:, k[i] + 1]
            n = (a + s[i] * (b - a) - p) / d[i]
            J[i] = n @ ((1.0 - s[i]) * dline[:, k[i], :] + s[i] * dline[:, k[i] + 1, :])
    return d, J
