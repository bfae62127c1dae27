"""What a fit determines: intervals, identifiability, and a verdict per panel.

**Intervals.**  Each digitized point is read with an error of about u_p/2 (the
packaged uncertainty is a 2-sigma bound), so the statistical residuals are
d_i/(u_p/2) and the Jacobian of the fit (weighted per panel by 1/(u_p√n_p)) is
rescaled row by row.  The covariance is s²·(JᵀWJ)⁻¹ with s² the reduced χ² when
it exceeds 1 (the model does not explain the data within the reading error, so
the error scale is taken from the misfit), and 95 % intervals are ±1.96σ.  The
reading errors are systematic and correlated along a stroke, so these intervals
are optimistic; they say what the data *can* tell apart, not a coverage
guarantee.  The inverse is taken through the singular values of the Jacobian
scaled by the parameters' scales: every singular value enters (a small one
widens the intervals of the parameters along its direction), except those below
:data:`RANK_RTOL` times the largest, which are zero to round-off: a parameter
with a weight above 10⁻³ on such a direction is undetermined (an infinite
interval).

**Determined** means a finite 95 % interval narrower than :data:`DETERMINED_FRACTION`
of the parameter's search box, and not at a bound.

**Verdict per panel.**  A panel is explained when its rms difference is at most
:data:`~dsclab.verify.studies.paper_data.FLAG_RATIO` times its reading
uncertainty.  Otherwise the remaining residual d(t) is described by whichever
single shape explains most of Σd²: an *offset* (d ≈ c), a *lag* (d ≈ λ·ẏ: the
paper's curve is the simulation delayed by λ) or a *scale* (d ≈ (1 − 1/k)·y: the
paper's curve is the simulation divided by k); and by the released parameter
that would remove most of it in one linearized step (``search._release_scores``).

Examples
--------
>>> import numpy as np
>>> t = np.linspace(0.5, 10, 400); y = np.sin(t)
>>> shape_of(0.1 * np.cos(t), t, y)[0]        # d = 0.1·ẏ: a lag of 0.1 s
'lag'
>>> round(shape_of(0.1 * np.cos(t), t, y)[1], 3)
0.1
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..paper_data import FLAG_RATIO
from .parameters import ParameterSet
from .residuals import Panels

__all__ = ["Estimate", "Identifiability", "PanelVerdict", "estimates", "shape_of",
           "RANK_RTOL", "DETERMINED_FRACTION", "Z95"]

#: Singular values below this times the largest are treated as zero (numerical rank); the
#: others all enter the covariance, so a small one widens the intervals of the parameters
#: that load on it.
RANK_RTOL = 1e-12
#: A parameter is determined when its 95 % half-width is below this fraction of its box.
DETERMINED_FRACTION = 0.05
#: Two-sided 95 % normal quantile.
Z95 = 1.959963984540054


@dataclass(frozen=True)
class Estimate:
    """One fitted constant with its 95 % interval.

    Attributes
    ----------
    name, label, unit : str
    stated, value : float
        Start (the stated assumption) and fitted value.
    half_width : float
        95 % half-width (inf when undetermined by the data).
    determined : bool
    at_bound : bool
        The value sits on its search box (the interval is then not meaningful).
    prior : float or None
        Relative prior of a released parameter.
    """

    name: str
    label: str
    unit: str
    stated: float
    value: float
    half_width: float
    determined: bool
    at_bound: bool
    prior: float | None = None

    @property
    def interval(self) -> tuple[float, float]:
        return (self.value - self.half_width, self.value + self.half_width)

    def to_dict(self) -> dict:
        hw = self.half_width if math.isfinite(self.half_width) else None
        return {"name": self.name, "label": self.label, "unit": self.unit,
                "stated": self.stated, "value": self.value, "half_width_95": hw,
                "determined": self.determined, "at_bound": self.at_bound, "prior": self.prior}


@dataclass(frozen=True)
class Identifiability:
    """Singular values and correlations of the fit at its optimum.

    Attributes
    ----------
    names : tuple of str
    singular_values : ndarray
        Of the statistically weighted Jacobian with columns scaled by the parameters'
        scales, largest first.
    correlation : ndarray (n, n)
        NaN for undetermined parameters.
    reduced_chi2 : float
        χ²/(N − n) with the half-uncertainty reading errors.
    rank : int
        Singular values above :data:`RANK_RTOL` times the largest.
    """

    names: tuple
    singular_values: np.ndarray
    correlation: np.ndarray
    reduced_chi2: float
    rank: int

    def strongest_correlations(self, k: int = 5) -> list[tuple[str, str, float]]:
        """The ``k`` largest |correlations| between distinct determined parameters."""
        n = len(self.names)
        pairs = [(self.names[i], self.names[j], float(self.correlation[i, j]))
                 for i in range(n) for j in range(i + 1, n)
                 if math.isfinite(self.correlation[i, j])]
        return sorted(pairs, key=lambda p: -abs(p[2]))[:k]


def _row_weights(panels: Panels, n_prior: int) -> np.ndarray:
    """Factor turning the fit's rows into d_i/(u_p/2) (prior rows stay as they are)."""
    w = []
    for name in panels.names:
        n = panels.count(name)
        w += [2.0 * math.sqrt(n)] * n
    return np.r_[np.array(w), np.ones(n_prior)]


def estimates(parameters: ParameterSet, panels: Panels, theta, r, J):
    """95 % intervals, determinedness and the identifiability summary at ``theta``.

    ``r`` and ``J`` are the fit's residuals and Jacobian there.

    Returns
    -------
    (list of Estimate, Identifiability)

    Examples
    --------
    Two parameters, only their sum seen by the data:

    >>> from dsclab.design.scenario import Scenario
    >>> ps = ParameterSet.for_scenario(Scenario.load('paper'))
    >>> pan = Panels.paper()
    >>> n = sum(pan.count(p) for p in pan.names)
    >>> J = np.zeros((n, len(ps))); J[:, 0] = J[:, 1] = 1.0 / np.sqrt(n)
    >>> est, ident = estimates(ps, pan, ps.stated, np.zeros(n), J)
    >>> est[0].determined, ident.rank
    (False, 1)
    """
    theta = np.asarray(theta, float)
    wrow = _row_weights(panels, r.size - sum(panels.count(p) for p in panels.names))
    Js, rs = J * wrow[:, None], r * wrow
    N, n = Js.shape
    chi2 = float(rs @ rs)
    red = chi2 / max(N - n, 1)
    s2 = max(red, 1.0)
    scale = parameters.scale
    U, sv, Vt = np.linalg.svd(Js * scale[None, :], full_matrices=False)
    keep = sv > RANK_RTOL * (sv[0] if sv.size and sv[0] > 0 else 1.0)
    rank = int(keep.sum())
    # covariance of the scaled parameters on the informative subspace
    Vk = Vt[keep].T
    cov_scaled = (Vk / sv[keep] ** 2) @ Vk.T * s2
    cov = cov_scaled * scale[:, None] * scale[None, :]
    # a parameter that loads on a null direction is undetermined
    null = Vt[~keep].T
    loads = np.sum(null ** 2, axis=1) if null.size else np.zeros(n)
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    sd = np.where(loads > 1e-3, np.inf, sd)
    lo, hi = parameters.lower, parameters.upper
    out = []
    for j, p in enumerate(parameters.parameters):
        hw = Z95 * sd[j]
        width = hi[j] - lo[j]
        at_bound = bool(min(theta[j] - lo[j], hi[j] - theta[j]) <= 1e-6 * width)
        det = bool(math.isfinite(hw) and hw < DETERMINED_FRACTION * width and not at_bound)
        out.append(Estimate(p.name, p.label, p.unit, p.stated, float(theta[j]), float(hw), det,
                            at_bound, p.prior))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    corr[~np.isfinite(corr)] = np.nan
    np.fill_diagonal(corr, [1.0 if math.isfinite(v) else np.nan for v in sd])
    return out, Identifiability(parameters.names, sv, corr, red, rank)


def shape_of(d, t, y) -> tuple[str, float, float]:
    """The single shape that explains most of the residual ``d`` of a curve ``y(t)``.

    Returns ``(shape, value, fraction)``: ``'offset'`` (value c of d ≈ c), ``'lag'``
    (λ in s of d ≈ λ·ẏ, the paper's curve delayed by λ against the simulation)
    or ``'scale'`` (k of d ≈ (1 − 1/k)·y, the simulation k times the paper's), and
    the fraction of Σd² it removes.
    """
    d, t, y = (np.asarray(a, float) for a in (d, t, y))
    if d.size < 3 or not np.any(d):
        return ("", math.nan, 0.0)
    ydot = np.gradient(y, t)
    total = float(d @ d)
    best = ("", math.nan, 0.0)
    for name, x in (("offset", np.ones_like(d)), ("lag", ydot), ("scale", y)):
        xx = float(x @ x)
        if xx == 0:
            continue
        beta = float(x @ d) / xx
        frac = 1.0 - float((d - beta * x) @ (d - beta * x)) / total
        if frac > best[2]:
            value = beta if name != "scale" else (1.0 / (1.0 - beta) if beta != 1 else math.inf)
            best = (name, value, frac)
    return best


@dataclass(frozen=True)
class PanelVerdict:
    """Before/after ratio of one panel and what remains.

    Attributes
    ----------
    panel : str
    before, after : float
        rms / reading uncertainty with the stated and the fitted constants.
    explained : bool
        ``after`` ≤ FLAG_RATIO.
    shape, shape_value, shape_fraction
        :func:`shape_of` of the remaining residual ('' when explained or for the path).
    release, release_change, release_after
        The released parameter that removes most of the remaining residual in one
        linearized step, its relative change, and the panel's predicted ratio after it
        ('' when none improves the panel by 10 % or more).
    """

    panel: str
    before: float
    after: float
    explained: bool
    shape: str = ""
    shape_value: float = math.nan
    shape_fraction: float = 0.0
    release: str = ""
    release_change: float = math.nan
    release_after: float = math.nan

    def describe(self) -> str:
        """One phrase: explained, or what the remaining residual looks like."""
        if self.explained:
            return f"explained within {FLAG_RATIO:g}x the reading uncertainty"
        text = f"not explained ({self.after:.3g}x)"
        lead = "mostly" if self.shape_fraction >= 0.5 else "the largest single shape is"
        if self.shape == "offset":
            text += f"; {lead} an offset of {self.shape_value:+.3g}"
        elif self.shape == "lag":
            text += (f"; {lead} a lag: the paper's curve is the simulation delayed by "
                     f"{self.shape_value:+.3g} s")
        elif self.shape == "scale":
            text += f"; {lead} a scale: the simulation is {self.shape_value:.3g}x the paper's"
        if self.shape:
            text += f" ({100 * self.shape_fraction:.0f} % of it)"
        if self.release:
            text += (f"; releasing {self.release} ({100 * self.release_change:+.2g} %) would "
                     f"bring it to about {self.release_after:.3g}x (linearized)")
        return text

    def to_dict(self) -> dict:
        def clean(v):
            return None if isinstance(v, float) and not math.isfinite(v) else v
        return {k: clean(getattr(self, k)) for k in self.__dataclass_fields__} | \
            {"description": self.describe()}
