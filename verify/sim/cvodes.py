"""CasADi's cvodes on the closed loop, restarted wherever the right-hand side jumps.

The disturbance τ_d is zero-order held over ``disturbance.hold`` seconds
(:meth:`~dsclab.design.scenario.Disturbance.sample`), so the closed loop's
right-hand side is discontinuous at every hold boundary.  A multistep solver
that steps across such a jump with its old history fails ("the error test
failed repeatedly or with |h| = hmin").  Here the run is cut into
*segments* at every output sample, every hold boundary and every jump of the
reference schedule (:func:`segments`); CVODES is restarted at the start of
each segment, with the disturbance constant on it.  Output samples that fall
inside a hold interval are segment ends like any other.  With the
disturbance off, one CVODES run covers a whole chunk of output samples.

Each segment is integrated in normalized time ``s ∈ [0, 1]``:
``dX/ds = L · f(t0 + s·L, X, p, τ_d)`` with ``(p, τ_d, L, t0)`` as parameters,
so one integrator serves every segment and ``mapaccum`` runs a block of
segments in one call.  The right-hand side and its Jacobian are compiled (and
cached) like the RK4 rollout.

A solver failure is never turned into NaN: :func:`cvodes_chunks` raises
:class:`SolverFailure` with the number of good samples, the time and step
size CVODES reported (converted to absolute time) and its message, and
:func:`~dsclab.verify.sim.simulation.simulate` reports it as an
:class:`~dsclab.verify.sim.errors.IntegratorError` with the partial trace.

Examples
--------
Output grid 0, 1, 2 ms, a hold of 1.5 ms: four segments; the one ending at
the hold boundary 1.5 ms ends at no output sample (-1).

>>> import numpy as np
>>> seg = segments(np.arange(3) * 1e-3, hold=1.5e-3)
>>> np.round(seg.start * 1e3, 6).tolist(), seg.sample.tolist()
([0.0, 1.0, 1.5], [1, -1, 2])
>>> parse_cvodes_message("At t = 0.25 and h = 1e-10, the error test failed.", t0=1.0, length=0.004)
(1.001, 4e-13, 'the error test failed')
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import re
import sys
import tempfile
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from ...design.compile import compiled
from ...design.errors import ScenarioError
from ...design.functions import N_X, closed_loop_function
from ...design.scenario import Scenario

__all__ = ["Segments", "segments", "SolverFailure", "cvodes_chunks", "compiled_rhs",
           "parse_cvodes_message",
           "MAX_NUM_STEPS", "MAX_SEGMENTS", "HINT"]

#: CVODES's ``max_num_steps`` per segment (or per chunk with the disturbance off).
MAX_NUM_STEPS = 100_000
#: Most segments (output samples + hold boundaries) one cvodes run may have.
MAX_SEGMENTS = 10_000_000
#: What to try when cvodes itself fails.
HINT = ("try --integrator rk4 (with a smaller --dt if it diverges), or looser "
        "simulation.rtol / simulation.atol in the scenario")


@dataclass(frozen=True)
class Segments:
    """The pieces of a cvodes run: CVODES restarts at each ``start``.

    Attributes
    ----------
    start, length : ndarray
        Start time and length of each segment (s).
    sample : ndarray of int
        Index of the output sample at the segment's end, or -1 (a hold
        boundary or schedule jump between two samples).
    """

    start: np.ndarray
    length: np.ndarray
    sample: np.ndarray

    @property
    def n(self) -> int:
        """Number of segments."""
        return int(self.start.size)

    @property
    def mid(self) -> np.ndarray:
        """Midpoints, where the held disturbance of each segment is read."""
        return self.start + 0.5 * self.length


def segments(t: np.ndarray, *, hold: float | None = None, jumps=()) -> Segments:
    """Cut the output grid ``t`` at the hold boundaries ``k · hold`` and at ``jumps``.

    A cut closer than 1e-9 of the shorter of the two steps to an output sample
    is merged with it, so a hold that is a multiple of the step (or the
    reverse) adds no sliver segments.

    Examples
    --------
    >>> import numpy as np
    >>> segments(np.arange(5) * 0.5e-3, hold=1e-3).n      # hold a multiple of dt
    4
    >>> s = segments(np.arange(2) * 1e-3, hold=0.25e-3)   # dt a multiple of hold
    >>> s.n, s.sample.tolist()
    (4, [-1, -1, -1, 1])
    >>> segments(np.arange(3) * 1.0, jumps=[1.5, 7.0]).sample.tolist()
    [1, -1, 2]
    """
    t = np.asarray(t, dtype=float)
    t_end = float(t[-1])
    dt = float(t[1] - t[0]) if t.size > 1 else t_end
    cuts = [np.asarray([j for j in jumps if t[0] < j < t_end], dtype=float)]
    step = dt
    if hold is not None:
        count = math.floor(t_end / hold + 1e-9)
        if count + t.size > MAX_SEGMENTS:
            raise ScenarioError("disturbance.hold", f"at most {MAX_SEGMENTS:.0e} hold intervals "
                                "and samples for integrator = \"cvodes\"",
                                hold, detail=f"duration / hold = {t_end / hold:.3g}")
        cuts.append(np.arange(1, count + 1) * hold)
        step = min(dt, hold)
    extra = np.sort(np.concatenate(cuts))
    tol = 1e-9 * step
    if extra.size:
        i = np.clip(np.searchsorted(t, extra), 1, t.size - 1)
        near = np.minimum(np.abs(extra - t[i - 1]), np.abs(extra - t[i]))
        extra = extra[(near > tol) & (extra < t_end - tol)]
        if extra.size > 1:
            extra = extra[np.concatenate([[True], np.diff(extra) > tol])]
    points = np.concatenate([t, extra])
    index = np.concatenate([np.arange(t.size), np.full(extra.size, -1)])
    order = np.argsort(points, kind="stable")
    points, index = points[order], index[order]
    return Segments(start=points[:-1], length=np.diff(points), sample=index[1:])


class SolverFailure(RuntimeError):
    """CVODES failed; ``good`` output samples (0 .. good-1) of ``X`` are valid.

    Attributes
    ----------
    good : int
        Number of valid samples.
    time : float
        When CVODES failed (its own report, else the start of the segment), s.
    step : float or None
        The last step size CVODES reported (s).
    message : str
        What CVODES said, on one line.
    """

    def __init__(self, *, good: int, time: float, step: float | None, message: str):
        self.good, self.time, self.step, self.message = good, time, step, message
        super().__init__(message)


_AT = re.compile(r"At t = ([-+0-9.eEinfa]+)(?: and h = ([-+0-9.eEinfa]+))?,?\s*(.*)")
_FLAG = re.compile(r'CVode returned "([A-Z_]+)"')


def parse_cvodes_message(text: str, *, t0: float, length: float
                         ) -> tuple[float | None, float | None, str]:
    """(t, h, message) of the last "At t = ..." line of CVODES, in absolute time.

    CVODES runs each segment in normalized time ``s ∈ [0, 1]``, so its ``t``
    is ``t0 + s · length`` and its ``h`` is ``h · length``.  Without such a
    line: ``(None, None, last non-empty line)``.

    Examples
    --------
    >>> parse_cvodes_message("At t = 0.5, mxstep steps taken before reaching tout.",
    ...                      t0=2.0, length=0.002)
    (2.001, None, 'mxstep steps taken before reaching tout')
    >>> parse_cvodes_message("", t0=0, length=1)
    (None, None, '')
    """
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    for line in reversed(lines):
        m = _AT.search(line)
        if m:
            try:
                s = float(m.group(1))
                h = float(m.group(2)) if m.group(2) else None
            except ValueError:
                continue
            return (t0 + s * length, None if h is None else h * length,
                    m.group(3).strip().rstrip("."))
    return None, None, lines[-1] if lines else ""


@contextlib.contextmanager
def _captured_stderr():
    """Collect what the solver writes to stderr into a list (one string, on exit).

    CasADi routes its messages (and SUNDIALS's, through its error handler) to
    Python's ``sys.stderr``; anything written by C code directly goes to file
    descriptor 2.  Both are caught, so a failure is reported once, in one line.
    """
    out: list[str] = []
    text = io.StringIO()
    try:
        sys.stderr.flush()
    except (AttributeError, OSError, ValueError):
        pass
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        saved = os.dup(2)
        os.dup2(tmp.fileno(), 2)
        try:
            with contextlib.redirect_stderr(text):
                yield out
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            out.append(tmp.read().decode("utf-8", "replace") + "\n" + text.getvalue())


def compiled_rhs(scenario: Scenario, *, force_vm: bool = False) -> tuple[ca.Function, bool]:
    """(right-hand side CVODES integrates, whether it is compiled C), cached per schedule.

    ``cvodes_rhs(s, X[18], q[39+4]) -> L · Xdot(t0 + s·L)`` with ``q = (p, τ_d, L, t0)``;
    its Jacobian is compiled into the same library.

    Examples
    --------
    >>> f, native = compiled_rhs(Scenario.paper())
    >>> f.name_in(), f.size1_in(2)
    (['s', 'X', 'q'], 43)
    """
    limits = scenario.actuator if scenario.actuator.active else None
    return _rhs(scenario.reference, scenario.controller, force_vm, limits)


@lru_cache(maxsize=8)
def _rhs(schedule, controller, force_vm: bool, limits=None) -> tuple[ca.Function, bool]:
    # with actuator limits the right-hand side has kinks (the clamp) and switches (the
    # freeze factor, the current limit); CVODES's error test shortens the step there
    f = closed_loop_function(schedule, controller, limits=limits)
    n_p = f.size1_in(2)
    s, X, q = ca.SX.sym("s"), ca.SX.sym("X", N_X), ca.SX.sym("q", n_p + 4)
    length, t0 = q[n_p + 2], q[n_p + 3]
    ode = length * f(t0 + s * length, X, q[:n_p], q[n_p:n_p + 2])[0]
    rhs = ca.Function("cvodes_rhs", [s, X, q], [ode], ["s", "X", "q"], ["ode"])
    # the Jacobian goes into the same library: CVODES's Newton iteration needs it.  The
    # backstepping loop's Jacobian is far larger (Remark 3): compiling it takes minutes,
    # so it runs in CasADi's virtual machine.
    dsc = controller is None or controller.kind == "dsc"
    lib = compiled([rhs, rhs.jacobian()], tag="cvodes_rhs", force_vm=force_vm or not dsc)
    return lib["cvodes_rhs"], lib.native


@lru_cache(maxsize=32)
def _integrator(rhs: ca.Function, n_out: int, rtol: float, atol: float,
                max_num_steps: int) -> ca.Function:
    """CVODES over s ∈ [0, 1] with ``n_out`` equally spaced outputs: ``F(x0, q) -> X[18×n_out]``."""
    s, X, q = ca.MX.sym("s"), ca.MX.sym("X", N_X), ca.MX.sym("q", rhs.size1_in(2))
    dae = {"t": s, "x": X, "p": q, "ode": rhs(s, X, q)}
    grid = np.arange(1, n_out + 1) / n_out
    integ = ca.integrator("cvodes_segment", "cvodes", dae, 0.0, grid,
                          {"abstol": atol, "reltol": rtol, "max_num_steps": max_num_steps})
    x0, p = ca.MX.sym("x0", N_X), ca.MX.sym("q", rhs.size1_in(2))
    xf = integ(x0=x0, p=p)["xf"]
    return ca.Function(f"cvodes_{n_out}", [x0, p], [xf[:, -1], xf], ["x0", "q"], ["xf", "X"])


@lru_cache(maxsize=8)
def _block(rhs: ca.Function, k: int, *args) -> ca.Function:
    """``k`` one-segment integrators chained by ``mapaccum`` (one call for ``k`` segments)."""
    return _integrator(rhs, 1, *args).mapaccum("cvodes_block", k)


def _call(fn: ca.Function, x0: np.ndarray, Q: np.ndarray):
    """Evaluate, collecting the solver's own output; (X or None, stderr text, CVode flag)."""
    with _captured_stderr() as err:
        try:
            X = np.asarray(fn(x0, Q)[1])
            flag = None
        except RuntimeError as exc:
            X = None
            m = _FLAG.search(str(exc))
            flag = m.group(1) if m else " ".join(str(exc).split()[-8:])
    return X, err[0] if err else "", flag


def cvodes_chunks(scenario: Scenario, p: np.ndarray, t: np.ndarray, X: np.ndarray, *,
                  chunk: int, force_vm: bool = False):
    """Fill ``X`` (column 0 given) on the grid ``t``; yields each ``(start, stop)`` sample range done.

    After a yield, ``X[:, start + 1:stop + 1]`` holds the states at
    ``t[start + 1:stop + 1]``.

    Raises
    ------
    SolverFailure
        When CVODES fails, with the number of good samples.
    """
    opts, dist = scenario.simulation, scenario.disturbance
    rhs = compiled_rhs(scenario, force_vm=force_vm)[0]
    jumps = [j[0] for j in scenario.reference.jumps()]
    noisy = dist.active
    n = t.size - 1
    if noisy:
        seg = segments(t, hold=dist.hold, jumps=jumps)
    else:
        # nothing is held: one CVODES run per chunk of output samples, restarted only
        # at chunk ends and at the sample nearest to each jump of the reference
        dt = float(t[1] - t[0])
        cuts = {int(round(j / dt)) for j in jumps} | set(range(0, n, chunk)) | {n}
        ends = np.array(sorted(c for c in cuts if 0 <= c <= n))
        seg = Segments(start=t[ends[:-1]], length=t[ends[1:]] - t[ends[:-1]], sample=ends[1:])
    tau = dist.sample(seg.mid) if noisy else np.zeros((2, seg.n))
    Q = np.vstack([np.repeat(p[:, None], seg.n, axis=1), tau, seg.length, seg.start])
    args = (opts.rtol, opts.atol, MAX_NUM_STEPS)
    x = X[:, 0].copy()
    done = 0                      # samples 0..done of X are filled
    j = 0
    while j < seg.n:
        if noisy:  # a block of segments, one mapaccum call
            k = min(chunk, seg.n - j)
            fn = _block(rhs, k, *args)
        else:      # one segment with its samples on a grid
            k = 1
            fn = _integrator(rhs, int(seg.sample[j]) - done, *args)
        out, text, flag = _call(fn, x, Q[:, j:j + k])
        if out is None:
            _locate_failure(rhs, args, seg, Q, j, k, noisy, x, X, done, (text, flag))
        if noisy:
            idx = seg.sample[j:j + k]
            keep = idx >= 0
            X[:, idx[keep]] = out[:, keep]
            x = out[:, -1].copy()
            last = int(idx[keep][-1]) if keep.any() else done
        else:
            last = int(seg.sample[j])
            X[:, done + 1:last + 1] = out
            x = out[:, -1].copy()
        j += k
        if last > done:
            yield done, last
            done = last


def _failure(text: str, flag: str | None, *, good: int, t0: float, length: float):
    t_fail, h, msg = parse_cvodes_message(text, t0=t0, length=length)
    msg = f"{msg} ({flag})" if msg and flag else (msg or flag or "no message")
    return SolverFailure(good=good, time=t0 if t_fail is None else t_fail, step=h, message=msg)


def _locate_failure(rhs, args, seg: Segments, Q, j: int, k: int, held: bool, x, X,
                    done: int, first: tuple[str, str | None]):
    """Re-run a failed block one output step at a time to find where it fails; raises.

    A chunk run without restarts (disturbance off) may fail as a whole although
    each sample step passes alone (e.g. too many steps): then the chunk's own
    failure is reported, located by CVODES's time in the chunk.
    """
    good0 = done
    one = _integrator(rhs, 1, *args)
    for i in range(j, j + k):
        if held:
            pieces = [(Q[:, i:i + 1], int(seg.sample[i]))]
        else:  # a chunk without restarts: retry it sample by sample
            n_out = int(seg.sample[i]) - done
            step = seg.length[i] / n_out
            pieces = []
            for m in range(n_out):
                q = Q[:, i:i + 1].copy()
                q[-2, 0], q[-1, 0] = step, seg.start[i] + m * step
                pieces.append((q, done + m + 1))
        for q, sample in pieces:
            out, text, flag = _call(one, x, q)
            if out is None:
                raise _failure(text, flag, good=done + 1, t0=float(q[-1, 0]),
                               length=float(q[-2, 0]))
            x = out[:, -1].copy()
            if sample >= 0:
                X[:, sample] = x
                done = sample
    # every step passes alone: report the block's own failure, no sample of it kept
    if held:  # CVODES's time is relative to an unknown segment of the block
        raise _failure("", first[1], good=good0 + 1, t0=float(Q[-1, j]), length=0.0)
    raise _failure(first[0], first[1], good=good0 + 1, t0=float(Q[-1, j]),
                   length=float(Q[-2, j]))
