"""What ``dsclab fit`` adjusts: the constants the paper did not print, and released ones.

The paper's Section IV leaves open δ1, δ2, the filter initial states x2f(0),
x3f(0) of (16), (23), and states z(0), ia(0), â(0) only in words.  They are
the default free parameters (:func:`default_parameters`), each with a search
box and a scale (what one unit of the optimizer's step means), plus a time
offset between the figures and the simulation.  ``--release NAME[=PRIOR]``
frees a printed physical parameter or gain as well, with a Gaussian prior of
relative standard deviation PRIOR (default 20 %) around the printed value: the
fit then asks whether one misprinted number explains the rest.

A parameter's value enters either X(0) (``kind = "x0"``), the parameter vector
q = (phys, gains, h) (``kind = "q"``) or the sample times (``"offset"``);
:class:`ParameterSet` builds X(0), q and the seeds ∂X(0)/∂θ, ∂q/∂θ of the
sensitivity rollout, and writes a fitted θ back into a scenario.

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> ps = ParameterSet.for_scenario(Scenario.load('paper'), release={'gamma4': 0.2})
>>> ps.names[:3], ps.names[-1], len(ps)
(('delta1', 'delta2', 'x2f_1'), 'gamma4', 16)
>>> parse_release(['kt1', 'gamma4=10%', 'R=0.05'])
{'kt1': 0.2, 'gamma4': 0.1, 'R': 0.05}
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from ....design.errors import ScenarioError
from ....design.functions import N_P, N_X, X_LAYOUT
from ....design.initial import initial_state
from ....design.params import Gains, PhysicalParams
from ....design.scenario import Scenario
from ...sim.simulation import parameter_vector

__all__ = ["FitParameter", "ParameterSet", "parse_release", "DEFAULT_PRIOR", "RELEASABLE",
           "OFFSET_BOUND"]

#: Relative prior standard deviation of a released parameter without ``=PRIOR``.
DEFAULT_PRIOR = 0.2
#: |time offset| bound (s): well inside one 0.5 s sample of the figures.
OFFSET_BOUND = 0.4
#: Names that ``--release`` accepts: every physical parameter and every gain but δ1, δ2
#: (always free).
RELEASABLE = tuple(n for n in (*PhysicalParams.names(), *Gains.names())
                   if n not in ("delta1", "delta2"))
_N_PHYS = len(PhysicalParams.names())


@dataclass(frozen=True)
class FitParameter:
    """One free constant of the fit.

    Attributes
    ----------
    name : str
        Identifier (``'delta1'``, ``'x2f_1'``, ``'ahat_4'``, ``'time_offset'``, ``'kt1'``).
    label : str
        How text and figures name it (``'x2f(0)[1]'``).
    unit : str
        SI unit, ``''`` for plain numbers.
    kind : str
        ``'x0'``, ``'q'`` or ``'offset'``.
    index : int
        Row of X(0) or of q (-1 for the offset).
    stated : float
        The value the stated-assumption scenario uses (the start of the fit).
    lower, upper : float
        Search box.
    scale : float
        Typical size of a change (the optimizer's variable scaling).
    prior : float or None
        Relative prior standard deviation (released parameters only).
    """

    name: str
    label: str
    unit: str
    kind: str
    index: int
    stated: float
    lower: float
    upper: float
    scale: float
    prior: float | None = None


def parse_release(items: Sequence[str]) -> dict[str, float]:
    """``['kt1', 'gamma4=10%', 'R=0.05']`` → name → relative prior (default :data:`DEFAULT_PRIOR`).

    Raises
    ------
    ScenarioError
        (a ValueError) naming ``--release`` for an unknown name, a repeated one, or a
        prior that is not a positive finite number (``10%`` or ``0.1``), or at least 10
        (1000 %).

    Examples
    --------
    >>> parse_release(['k1=5%'])
    {'k1': 0.05}
    >>> parse_release(['k9'])
    Traceback (most recent call last):
    ...
    dsclab.design.errors.ScenarioError: --release: expected a physical parameter or gain (R, d, r, m_c, m_w, I_c, I_w, I_m, d11, d22, ra1, ra2, la1, la2, ke1, ke2, kt1, kt2, n1, n2, dm1, dm2, k1, k2, k3, k4, k5, gamma1, gamma2, gamma3, gamma4, sigma1, sigma2, sigma3, sigma4, tau2, tau3), got 'k9'
    """
    out: dict[str, float] = {}
    for item in items:
        if not isinstance(item, str):
            raise ScenarioError("--release", "NAME or NAME=PRIOR", item)
        name, _, prior_text = item.partition("=")
        name = name.strip()
        if name not in RELEASABLE:
            if name in ("delta1", "delta2"):
                raise ScenarioError("--release", f"a printed constant ({name} is always fitted)",
                                    name)
            raise ScenarioError("--release", f"a physical parameter or gain "
                                f"({', '.join(RELEASABLE)})", name)
        if name in out:
            raise ScenarioError("--release", "each name once", name)
        prior = DEFAULT_PRIOR
        if prior_text:
            m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(%?)\s*", prior_text)
            if m is None:
                raise ScenarioError(f"--release {name}", "a positive prior like 20% or 0.2",
                                    prior_text)
            prior = float(m.group(1)) / (100.0 if m.group(2) else 1.0)
            if not (math.isfinite(prior) and 0.0 < prior < 10.0):
                raise ScenarioError(f"--release {name}", "a prior above 0 and below 1000%",
                                    prior_text)
        out[name] = prior
    return out


def _x0_parameters(x0: np.ndarray) -> list[FitParameter]:
    L = X_LAYOUT
    spec = [  # (name, label, unit, row, half-width of the box, scale)
        ("x2f_1", "x2f(0)[1]", "rad/s", L["x2f"].start, 200.0, 5.0),
        ("x2f_2", "x2f(0)[2]", "rad/s", L["x2f"].start + 1, 200.0, 5.0),
        ("x3f_1", "x3f(0)[1]", "A", L["x3f"].start, 100.0, 5.0),
        ("x3f_2", "x3f(0)[2]", "A", L["x3f"].start + 1, 100.0, 5.0),
        ("z_1", "z(0)[1]", "rad/s", L["x2"].start, 20.0, 1.0),
        ("z_2", "z(0)[2]", "rad/s", L["x2"].start + 1, 20.0, 1.0),
        ("ia_1", "ia(0)[1]", "A", L["x3"].start, 20.0, 1.0),
        ("ia_2", "ia(0)[2]", "A", L["x3"].start + 1, 20.0, 1.0),
        ("ahat_1", "â1(0)", "", L["ahat"].start, 50.0, 1.0),
        ("ahat_2", "â2(0)", "", L["ahat"].start + 1, 50.0, 1.0),
        ("ahat_3", "â3(0)", "", L["ahat"].start + 2, 1.0, 0.01),
        ("ahat_4", "â4(0)", "", L["ahat"].start + 3, 1e-3, 1e-5),
    ]
    return [FitParameter(n, lab, u, "x0", row, float(x0[row]), float(x0[row]) - w,
                         float(x0[row]) + w, s) for n, lab, u, row, w, s in spec]


@dataclass(frozen=True)
class ParameterSet:
    """The free parameters of one fit and how they enter the rollout.

    Build with :meth:`for_scenario`.  ``x0`` and ``q`` are the stated scenario's
    X(0) and q (with ``h`` appended by :meth:`rollout_inputs`).
    """

    parameters: tuple[FitParameter, ...]
    x0: np.ndarray
    p: np.ndarray

    @classmethod
    def for_scenario(cls, scenario: Scenario, *,
                     release: Mapping[str, float] | None = None) -> "ParameterSet":
        """δ1, δ2, x2f(0), x3f(0), z(0), ia(0), â(0), the time offset, then ``release``."""
        release = dict(release or {})
        x0 = initial_state(scenario)
        p = parameter_vector(scenario)
        gi = _N_PHYS
        names = Gains.names()
        params = [FitParameter(d, d.replace("delta", "δ"), "", "q", gi + names.index(d),
                               float(p[gi + names.index(d)]), 1e-3, 100.0, 1.0)
                  for d in ("delta1", "delta2")]
        params += _x0_parameters(x0)
        off = float(scenario.figure_time_offset)
        params.append(FitParameter("time_offset", "time offset", "s", "offset", -1, off,
                                   -OFFSET_BOUND, OFFSET_BOUND, 0.05))
        all_names = (*PhysicalParams.names(), *names)
        for name, prior in release.items():
            if name not in RELEASABLE:
                raise ScenarioError("--release", "a physical parameter or gain", name)
            i = all_names.index(name)
            v = float(p[i])
            lo = v * max(1e-3, 1.0 - 5.0 * prior)
            params.append(FitParameter(name, name, "", "q", i, v, min(lo, v), v * (1 + 5 * prior),
                                       abs(v) * prior, prior))
        return cls(tuple(params), x0, p)

    def __len__(self) -> int:
        return len(self.parameters)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def stated(self) -> np.ndarray:
        return np.array([p.stated for p in self.parameters])

    @property
    def lower(self) -> np.ndarray:
        return np.array([p.lower for p in self.parameters])

    @property
    def upper(self) -> np.ndarray:
        return np.array([p.upper for p in self.parameters])

    @property
    def scale(self) -> np.ndarray:
        return np.array([p.scale for p in self.parameters])

    @property
    def offset_column(self) -> int | None:
        """The column of the time offset (None when it is not free)."""
        return self.names.index("time_offset") if "time_offset" in self.names else None

    def without(self, *names: str) -> "ParameterSet":
        """The same set with ``names`` held at their stated values."""
        return dataclasses.replace(self, parameters=tuple(p for p in self.parameters
                                                          if p.name not in names))

    def rollout_inputs(self, theta, h: float):
        """(X(0), q, ∂X(0)/∂θ, ∂q/∂θ, offset) at ``theta`` for the grid step ``h``."""
        theta = np.asarray(theta, float)
        x0, q = self.x0.copy(), np.r_[self.p, h]
        Qx = np.zeros((N_X, len(self)))
        Qq = np.zeros((N_P + 1, len(self)))
        offset = 0.0
        for j, (par, v) in enumerate(zip(self.parameters, theta)):
            if par.kind == "x0":
                x0[par.index] = v
                Qx[par.index, j] = 1.0
            elif par.kind == "q":
                q[par.index] = v
                Qq[par.index, j] = 1.0
            else:
                offset = float(v)
        return x0, q, Qx, Qq, offset

    def prior_rows(self, theta) -> tuple[np.ndarray, np.ndarray]:
        """Residual rows (θ − θ0)/(prior·|θ0|) of the released parameters and their Jacobian."""
        rows = [(j, p) for j, p in enumerate(self.parameters) if p.prior is not None]
        r = np.array([(theta[j] - p.stated) / (p.prior * abs(p.stated)) for j, p in rows])
        J = np.zeros((len(rows), len(self)))
        for i, (j, p) in enumerate(rows):
            J[i, j] = 1.0 / (p.prior * abs(p.stated))
        return r, J

    def apply(self, scenario: Scenario, theta) -> Scenario:
        """``scenario`` with the fitted values written into it (gains, physical, [initial],
        ``figure_time_offset``).

        Examples
        --------
        >>> s = Scenario.load('paper')
        >>> ps = ParameterSet.for_scenario(s)
        >>> th = ps.stated.copy(); th[ps.names.index('ahat_4')] = 6e-5
        >>> ps.apply(s, th).initial.ahat[3]
        6e-05
        """
        theta = np.asarray(theta, float)
        x0, q, *_ , offset = self.rollout_inputs(theta, 1.0)
        L = X_LAYOUT
        ini = dataclasses.replace(
            scenario.initial,
            wheel_velocity=tuple(float(v) for v in x0[L["x2"]]),
            current=tuple(float(v) for v in x0[L["x3"]]),
            ahat=tuple(float(v) for v in x0[L["ahat"]]),
            x2f=tuple(float(v) for v in x0[L["x2f"]]),
            x3f=tuple(float(v) for v in x0[L["x3f"]]))
        phys = PhysicalParams(**dict(zip(PhysicalParams.names(), map(float, q[:_N_PHYS]))))
        gains = Gains(**dict(zip(Gains.names(), map(float, q[_N_PHYS:N_P]))))
        return scenario.replace(initial=ini, physical=phys, gains=gains,
                                figure_time_offset=float(offset))
