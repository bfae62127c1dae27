"""The result of one closed-loop run, and its summary.

A :class:`Trace` holds every signal on the sample grid ``t`` (time along the
last axis).  ``trace.npz`` keys, all float arrays:

=========  =======  ==========================================================
key        shape    meaning
=========  =======  ==========================================================
t          (N,)     time, s
x1         (3, N)   robot posture x, y (m), θ (rad)
x2         (2, N)   wheel angular velocities v1, v2 (rad/s)
x3         (2, N)   armature currents i_a1, i_a2 (A)
x2f        (2, N)   filtered virtual velocity, (16)
x3f        (2, N)   filtered virtual current, (23)
ahat       (4, N)   estimates â1..â4, (15), (22), (27)
ref        (6, N)   x_r, y_r, θ_r, v_r, ω_r, v̇_r
S1         (3, N)   S11, S12 (m), S̄13 (rad), (10)
S13        (1, N)   S13 of (12)
S2         (2, N)   S2 of (17)
S3         (2, N)   S3 of (24)
xbar2      (2, N)   virtual control x̄2, (14)
xbar3      (2, N)   virtual control x̄3, (21)
u          (2, N)   motor voltages (V), (26)
tau_d      (2, N)   disturbance torque applied over [t_k, t_k+1)
=========  =======  ==========================================================

Examples
--------
>>> import numpy as np
>>> tr = Trace.empty(3)
>>> tr.x1.shape, tr.u.shape
((3, 3), (2, 3))
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["Trace", "SIGNALS", "DPI"]

#: Resolution (dots per inch) of the PNG figures drawn from traces: Fig. 2, Fig. 3, Remark 6.
DPI = 130

#: Signal name → number of rows, in ``trace.npz`` order.
SIGNALS = {"x1": 3, "x2": 2, "x3": 2, "x2f": 2, "x3f": 2, "ahat": 4, "ref": 6, "S1": 3,
           "S13": 1, "S2": 2, "S3": 2, "xbar2": 2, "xbar3": 2, "u": 2, "tau_d": 2}


@dataclass
class Trace:
    """Signals of one run on the grid ``t`` plus run metadata (``meta``)."""

    t: np.ndarray
    x1: np.ndarray
    x2: np.ndarray
    x3: np.ndarray
    x2f: np.ndarray
    x3f: np.ndarray
    ahat: np.ndarray
    ref: np.ndarray
    S1: np.ndarray
    S13: np.ndarray
    S2: np.ndarray
    S3: np.ndarray
    xbar2: np.ndarray
    xbar3: np.ndarray
    u: np.ndarray
    tau_d: np.ndarray
    meta: dict = field(default_factory=dict)

    @classmethod
    def empty(cls, n: int) -> "Trace":
        """A trace of ``n`` samples filled with NaN (for building)."""
        return cls(t=np.full(n, np.nan),
                   **{k: np.full((m, n), np.nan) for k, m in SIGNALS.items()})

    @property
    def n(self) -> int:
        """Number of samples."""
        return self.t.size

    def truncate(self, n: int) -> "Trace":
        """The first ``n`` samples."""
        return Trace(t=self.t[:n], meta=dict(self.meta),
                     **{k: getattr(self, k)[:, :n] for k in SIGNALS})

    def sample(self, times) -> dict[str, np.ndarray]:
        """Signals linearly interpolated at ``times``: name → (rows, len(times)).

        Examples
        --------
        >>> tr = Trace.empty(2); tr.t[:] = [0, 1]; tr.u[:] = [[0, 2], [0, 4]]
        >>> tr.sample([0.5])['u'].ravel().tolist()
        [1.0, 2.0]
        """
        times = np.atleast_1d(np.asarray(times, dtype=float))
        return {k: np.vstack([np.interp(times, self.t, row) for row in getattr(self, k)])
                for k in SIGNALS}

    def save(self, path: str | Path) -> Path:
        """Write ``trace.npz`` (keys of the module table, plus ``meta`` as JSON text)."""
        path = Path(path)
        arrays = {k: getattr(self, k) for k in ("t", *SIGNALS)}
        np.savez_compressed(path, meta=np.array(json.dumps(self.meta)), **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Trace":
        """Read a file written by :meth:`save`."""
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"])) if "meta" in data else {}
            return cls(t=data["t"], meta=meta, **{k: data[k] for k in SIGNALS})

    def summary(self, *, t_settle: float = 20.0) -> dict[str, Any]:
        """rms and max |·| of S11, S12, S̄13 after ``t_settle``, peaks of |u| and |i_a|, final â.

        Keys (``summary.json`` of ``dsclab simulate``): ``t_settle``; ``S11``,
        ``S12``, ``Sbar13`` (each ``{"rms", "max_abs"}`` over t ≥ t_settle);
        ``max_abs_u`` (V) and ``t_max_abs_u`` (s), the peak of |u1|, |u2| over the
        whole run (the spike at t = 0 on the paper's scenarios) and when it
        occurs; ``max_abs_u_late``, ``t_max_abs_u_late``, the same over
        t ≥ t_settle; ``max_abs_ia``, ``t_max_abs_ia``, ``max_abs_ia_late``,
        ``t_max_abs_ia_late`` for the armature currents (A); ``final_ahat``; and
        the run's metadata (``figure_time_offset`` among it, s: the paper's
        figures are compared with this run at t + offset).  A peak's time is its first sample; with no sample
        after ``t_settle`` the late values are None.  A run with actuator limits
        adds ``actuator`` (the limits), ``limits`` (where and how long each was
        active, :func:`dsclab.verify.sim.limits.limit_activity`) and ``notes``
        (Theorem 1 assumes no limits).  These are the metrics
        ``max_u``, ``max_u_late``, ``max_ia``, ``max_ia_late`` of
        :mod:`dsclab.verify.sim.metrics` up to which end samples count.

        Examples
        --------
        >>> tr = Trace.empty(3); tr.t[:] = [0, 10, 30]; tr.S1[:] = 1.0; tr.u[:] = -2.0
        >>> tr.u[0, 0] = 5.0; tr.x3[:] = [[0.0, 3.0, 1.0], [0.0, 0.0, -1.5]]; tr.ahat[:] = 0.0
        >>> s = tr.summary()
        >>> s['S11']['rms'], s['max_abs_u'], s['t_max_abs_u'], s['max_abs_u_late']
        (1.0, 5.0, 0.0, 2.0)
        >>> s['max_abs_ia'], s['t_max_abs_ia'], s['max_abs_ia_late'], s['t_max_abs_ia_late']
        (3.0, 10.0, 1.5, 30.0)
        """
        after = self.t >= t_settle
        out: dict[str, Any] = {"t_settle": t_settle}
        for i, name in enumerate(("S11", "S12", "Sbar13")):
            x = self.S1[i, after]
            out[name] = ({"rms": float(np.sqrt(np.mean(x**2))), "max_abs": float(np.max(np.abs(x)))}
                         if x.size else {"rms": None, "max_abs": None})
        for key, signal in (("u", self.u), ("ia", self.x3)):
            peak = np.max(np.abs(signal), axis=0)
            for suffix, mask in (("", np.ones_like(after)), ("_late", after)):
                if mask.any():
                    k = int(np.argmax(np.where(mask, peak, -np.inf)))
                    value, when = float(peak[k]), float(self.t[k])
                else:
                    value = when = None
                out[f"max_abs_{key}{suffix}"] = value
                out[f"t_max_abs_{key}{suffix}"] = when
        out["final_ahat"] = [float(v) for v in self.ahat[:, -1]]
        for key in ("scenario", "integrator", "dt", "noise", "seed", "native", "compile_seconds",
                    "run_seconds", "duration", "discretization", "controller_lib", "controller",
                    "adaptation", "integrator_requested", "step_statistics",
                    "figure_time_offset", "actuator", "limits", "notes", "sample_time",
                    "substeps", "step_discretization", "sensors", "delay", "held"):
            if key in self.meta:
                out[key] = self.meta[key]
        return out

    def __eq__(self, other) -> bool:  # arrays: compare values, not identity
        if not isinstance(other, Trace):
            return NotImplemented
        return all(np.array_equal(getattr(self, f.name), getattr(other, f.name), equal_nan=True)
                   for f in fields(self) if f.name != "meta")
