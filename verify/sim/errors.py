"""Exceptions and warnings of :mod:`dsclab.verify`.

Examples
--------
>>> issubclass(DivergenceError, RuntimeError), issubclass(IntegratorError, RuntimeError)
(True, True)
"""

from __future__ import annotations

from ...design.errors import CompilerWarning, DsclabWarning

__all__ = ["DivergenceError", "IntegratorError", "DsclabWarning", "CompilerWarning"]


class DivergenceError(RuntimeError):
    """A simulation became non-finite or left its plausible bound.

    Attributes
    ----------
    time : float
        Simulated time of the first bad sample (s).
    signal : str
        Name of the first bad signal, e.g. ``'x3[0] (ia1)'``.
    value : float
        Its value there.
    partial : object
        The :class:`~dsclab.verify.sim.trace.Trace` up to the last good sample.

    Examples
    --------
    >>> e = DivergenceError(time=1.5, signal='x2[0]', value=float('inf'), bound=1e6, hint='try cvodes')
    >>> str(e)
    'diverged at t = 1.5 s: x2[0] = inf exceeds the bound 1e+06; try cvodes'
    """

    def __init__(self, *, time: float, signal: str, value: float, bound: float, hint: str,
                 partial=None):
        self.time, self.signal, self.value, self.bound, self.partial = time, signal, value, bound, partial
        what = "is not finite" if value != value else f"exceeds the bound {bound:g}"  # NaN != NaN
        super().__init__(f"diverged at t = {time:g} s: {signal} = {value:g} {what}; {hint}")


class IntegratorError(RuntimeError):
    """The integrator itself failed (not the closed loop): a step-size collapse, too many steps.

    Reported as an integrator failure, never as divergence: the closed loop may be
    perfectly fine, and the cure is a different integrator or tolerance, not gentler gains.

    Attributes
    ----------
    time : float
        Simulated time of the failure (s): the solver's own t when it says, else the
        start of the failing integration interval.
    integrator : str
        The integrator's name, e.g. ``'cvodes'``.
    step : float or None
        The last step size the solver tried, when it says (s).
    solver_message : str
        What the solver said, on one line.
    partial : object
        The :class:`~dsclab.verify.sim.trace.Trace` up to the last good sample.

    Examples
    --------
    >>> e = IntegratorError(time=0.5, integrator='cvodes', step=1e-11,
    ...                     solver_message='error test failed', hint='try --integrator rk4')
    >>> str(e)
    'integrator cvodes failed at t = 0.5 s (step 1e-11 s): error test failed; try --integrator rk4'
    """

    def __init__(self, *, time: float, integrator: str, solver_message: str, hint: str,
                 step: float | None = None, partial=None):
        self.time, self.integrator, self.step = time, integrator, step
        self.solver_message, self.partial = solver_message, partial
        at = f" (step {step:g} s)" if step is not None else ""
        msg = " ".join(str(solver_message).split()) or "no message"
        super().__init__(f"integrator {integrator} failed at t = {time:g} s{at}: {msg}; {hint}")
