"""One least-squares fit: a hypothesis, its free parameters, trust-region Levenberg–Marquardt.

:class:`Problem` evaluates the weighted residuals of
:mod:`~dsclab.verify.studies.fit.residuals` at θ, nominal-only for a trial point
and with the exact Jacobian (forward sensitivities of the compiled rollout,
:mod:`~dsclab.verify.studies.fit.model`) when the optimizer asks for it.
:func:`solve` runs ``scipy.optimize.least_squares`` (``method='trf'``: a
trust-region Gauss–Newton / Levenberg–Marquardt that keeps θ in its box) with
that Jacobian and the parameters' scales, and returns a :class:`Solution`.

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> from dsclab.verify.studies.fit.hypotheses import Hypothesis
>>> from dsclab.verify.studies.fit.residuals import Panels
>>> from dsclab.verify.studies.fit.parameters import ParameterSet
>>> s = Scenario.load('paper')
>>> h = Hypothesis('rk4-10ms', 'rk4', 0.01, False)
>>> pb = Problem(s, h, ParameterSet.for_scenario(s), Panels.paper(until=2.0))
>>> sol = solve(pb, pb.parameters.stated, max_evaluations=3)
>>> sol.cost <= sol.start_cost, sol.evaluations <= 3
(True, True)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize as so

from ....design.scenario import Scenario
from .hypotheses import Hypothesis
from .model import SampledModel
from .parameters import OFFSET_BOUND, ParameterSet
from .residuals import Panels, Residuals, mean_square_ratio

__all__ = ["Problem", "Solution", "solve", "FTOL", "XTOL", "GTOL"]

#: Tolerances of ``least_squares`` (relative cost change, relative step, scaled gradient).
FTOL, XTOL, GTOL = 1e-6, 1e-7, 1e-10


class Problem:
    """Residuals and Jacobian of one hypothesis at θ (compiled once, then cached per θ).

    Parameters
    ----------
    scenario
        The stated scenario (the parameters' start values come from it).
    hypothesis
        A fixed-step :class:`~dsclab.verify.studies.fit.hypotheses.Hypothesis`.
    parameters, panels
        What is free and what is compared.
    """

    def __init__(self, scenario: Scenario, hypothesis: Hypothesis, parameters: ParameterSet,
                 panels: Panels):
        if not hypothesis.fixed_step:
            raise ValueError(f"hypothesis {hypothesis.name!r}: only rk4 and euler are fitted")
        self.scenario = hypothesis.apply(scenario)
        self.hypothesis, self.parameters, self.panels = hypothesis, parameters, panels
        self.h = hypothesis.dt
        self.model = SampledModel.build(self.scenario.reference, self.scenario.controller,
                                        method=hypothesis.integrator)
        horizon = float(panels.sample_times[-1]) + OFFSET_BOUND
        self.path_horizon = min(float(scenario.simulation.duration), horizon)
        n = int(math.ceil(horizon / self.h)) + 2
        self.tau = self.scenario.disturbance.sample(np.arange(n + 1) * self.h)

        self.evaluations = 0
        self.jacobians = 0
        self._cache: dict = {}

    def evaluate(self, theta, *, jacobian: bool) -> Residuals:
        """Residuals at ``theta`` (and their Jacobian when ``jacobian``)."""
        theta = np.asarray(theta, float)
        key = (theta.tobytes(), jacobian)
        if key in self._cache:
            return self._cache[key]
        x0, q, Qx, Qq, offset = self.parameters.rollout_inputs(theta, self.h)
        run = self.model.run(x0, q, self.tau, h=self.h,
                             sample_times=self.panels.sample_times + offset,
                             horizon=self.path_horizon, Qx=Qx if jacobian else None,
                             Qq=Qq if jacobian else None,
                             offset_column=self.parameters.offset_column)
        prior = self.parameters.prior_rows(theta)
        res = self.panels.residuals(run, prior=prior if prior[0].size else None)
        if jacobian:
            self.jacobians += 1
        else:
            self.evaluations += 1
        self._cache = {key: res}
        return res


@dataclass(frozen=True)
class Solution:
    """The outcome of one :func:`solve`.

    Attributes
    ----------
    hypothesis : Hypothesis
    theta, start : ndarray
        Final and starting parameters.
    cost, start_cost : float
        ‖r‖² at the end and at the start.
    ratios : dict
        panel → rms / reading uncertainty at the end.
    evaluations, jacobians : int
        Residual evaluations and Jacobians the optimizer asked for.
    converged : bool
        A tolerance was met (not the evaluation budget).
    message : str
        The optimizer's own words.
    seconds : float
    history : list of float
        ‖r‖² of every accepted evaluation, in order.
    """

    hypothesis: Hypothesis
    theta: np.ndarray
    start: np.ndarray
    cost: float
    start_cost: float
    ratios: dict
    evaluations: int
    jacobians: int
    converged: bool
    message: str
    seconds: float
    history: list = field(default_factory=list)

    @property
    def mean_square_ratio(self) -> float:
        """Mean over panels of (rms / uncertainty)² (priors excluded)."""
        return mean_square_ratio(self.ratios)


def solve(problem: Problem, start, *, max_evaluations: int = 60,
          on_evaluation=None) -> Solution:
    """Least squares from ``start`` with the exact Jacobian, within the parameters' box.

    Parameters
    ----------
    problem
        What to fit.
    start
        θ to start from (clipped into the box).
    max_evaluations
        Residual evaluations allowed (each Jacobian counts once more for time, not here).
    on_evaluation
        Called with the cost after every residual evaluation (for a progress bar).
    """
    ps = problem.parameters
    lo, hi, scale = ps.lower, ps.upper, ps.scale
    x0 = np.clip(np.asarray(start, float), lo, hi)
    x0 = np.where(x0 == lo, lo + 1e-12 * (hi - lo), np.where(x0 == hi, hi - 1e-12 * (hi - lo),
                                                             x0))
    t0 = time.perf_counter()
    history: list[float] = []
    first = problem.evaluate(x0, jacobian=False)

    # the optimizer works in u = (θ − θ_start)/scale: it starts at u = 0 with a trust
    # region of one scale per parameter (scipy's first radius is |u0|, or 1 at 0)
    def theta(u):
        return x0 + np.asarray(u, float) * scale

    def fun(u):
        res = problem.evaluate(theta(u), jacobian=False)
        history.append(res.cost)
        if on_evaluation is not None:
            on_evaluation(res.cost)
        return res.r

    def jac(u):
        return problem.evaluate(theta(u), jacobian=True).J * scale[None, :]

    sol = so.least_squares(fun, np.zeros_like(x0), jac=jac,
                           bounds=((lo - x0) / scale, (hi - x0) / scale), method="trf",
                           max_nfev=max_evaluations, ftol=FTOL, xtol=XTOL, gtol=GTOL)
    sol.x = theta(sol.x)
    final = problem.evaluate(sol.x, jacobian=False)
    return Solution(hypothesis=problem.hypothesis, theta=np.asarray(sol.x, float), start=x0,
                    cost=final.cost, start_cost=first.cost, ratios=final.ratios,
                    evaluations=int(sol.nfev), jacobians=int(sol.njev or 0),
                    converged=bool(sol.status > 0), message=str(sol.message),
                    seconds=time.perf_counter() - t0, history=history)
