"""Exceptions and warnings of :mod:`dsclab.verify`.

Examples
--------
>>> issubclass(DivergenceError, RuntimeError)
True
"""

from __future__ import annotations

from ...design.errors import CompilerWarning, DsclabWarning

__all__ = ["DivergenceError", "DsclabWarning", "CompilerWarning"]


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
