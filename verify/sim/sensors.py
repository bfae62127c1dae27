"""The measurement model of a sampled-data controller: encoders, current sensors, noise.

A measurement model, not a control law: what the controller step of
:func:`dsclab.design.discrete.controller_step_function` is given at each
sample instant t_k = k·T_s instead of the true state
(:class:`~dsclab.design.sampling.SampledData` holds the options):

posture (x, y, θ)
    measured exactly (no model of odometry or localization error).
wheel velocities x2
    with ``encoder_counts = N``: the wheel angle φ_i (integrated with the plant,
    φ̇_i = x2_i, φ_i(0) = 0) is read as ``c = floor(φ·N / 2π)`` counts and the
    velocity is the count difference over one sample, ``2π·(c_k − c_{k−1}) /
    (N·T_s)`` (:func:`encoder_velocity`).  Before t = 0 the wheel is taken to
    have turned at its initial velocity, φ_{−1} = −x2(0)·T_s, so the first
    measurement is the quantized x2(0).  Without encoders: the true x2(t_k).
armature currents x3
    with ``current_resolution = r``: rounded to the nearest multiple of r
    (:func:`quantize_current`; ``numpy.round``, halves to even).
noise
    Gaussian, standard deviations ``velocity_noise`` (rad/s) and
    ``current_noise`` (A), drawn once per sample: velocity noise is added to
    the (quantized) velocity, current noise to the current *before* rounding
    (the sensor's analogue noise, then its converter).  The draws come from
    ``numpy.random.default_rng([seed, SENSOR_STREAM])`` with the scenario's
    disturbance seed — a stream separate from the disturbance's own
    ``default_rng(seed)`` — as an (n_samples × 4) table of standard normals in
    the order (v1, v2, i_a1, i_a2), drawn whether or not each noise is on: the
    same seed gives the same noise, and switching one noise on does not change
    the other's draws.

Examples
--------
>>> import numpy as np
>>> encoder_counts(np.array([0.0, 2 * np.pi / 8 * 3.5]), 8).tolist()
[0.0, 3.0]
>>> float(encoder_velocity(10.0, 7.0, counts=1000, sample_time=0.01))   # 3 counts in 10 ms
1.8849555921538759
>>> quantize_current(np.array([0.26, -0.26]), 0.1).tolist()
[0.30000000000000004, -0.30000000000000004]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ...design.sampling import SampledData

__all__ = ["SENSOR_STREAM", "encoder_counts", "encoder_velocity", "quantize_current",
           "sensor_noise", "SensorModel"]

#: Second word of the sensor-noise seed, ``default_rng([seed, SENSOR_STREAM])`` ("sens").
SENSOR_STREAM = 0x73656E73


def encoder_counts(phi, counts: int) -> np.ndarray:
    """Encoder reading of the wheel angle ``phi`` (rad): ``floor(φ·N / 2π)`` counts (as floats).

    Examples
    --------
    >>> encoder_counts(-1e-9, 1024).tolist()
    -1.0
    """
    return np.floor(np.asarray(phi, dtype=float) * counts / (2.0 * math.pi))


def encoder_velocity(c_now, c_prev, *, counts: int, sample_time: float) -> np.ndarray:
    """Wheel velocity from two encoder readings one sample apart: ``2π·Δc / (N·T_s)`` (rad/s).

    Examples
    --------
    >>> float(encoder_velocity(1.0, 0.0, counts=2048, sample_time=0.001))   # one count per ms
    3.067961575771282
    """
    return (2.0 * math.pi / (counts * sample_time)) * (np.asarray(c_now, dtype=float)
                                                      - np.asarray(c_prev, dtype=float))


def quantize_current(i, resolution: float) -> np.ndarray:
    """A current sensor of resolution ``resolution`` (A): ``i`` rounded to its nearest multiple.

    Examples
    --------
    >>> quantize_current(0.0149, 0.01).tolist()
    0.01
    """
    return np.round(np.asarray(i, dtype=float) / resolution) * resolution


def sensor_noise(sampled: SampledData, *, seed: int, n_samples: int) -> np.ndarray | None:
    """The (n_samples × 4) noise table (v1, v2, i_a1, i_a2), or None when both noises are off.

    Column scales are ``velocity_noise``, ``velocity_noise``, ``current_noise``,
    ``current_noise``; the standard normals come from
    ``default_rng([seed, SENSOR_STREAM])`` (module docstring).

    Examples
    --------
    >>> s = SampledData(sample_time=0.01, velocity_noise=0.1)
    >>> a = sensor_noise(s, seed=3, n_samples=5)
    >>> a.shape, bool(np.all(a[:, 2:] == 0)), bool(np.array_equal(a, sensor_noise(s, seed=3, n_samples=5)))
    ((5, 4), True, True)
    >>> sensor_noise(SampledData(sample_time=0.01), seed=3, n_samples=5) is None
    True
    """
    if sampled.velocity_noise == 0.0 and sampled.current_noise == 0.0:
        return None
    rng = np.random.default_rng([int(seed), SENSOR_STREAM])
    scale = np.array([sampled.velocity_noise] * 2 + [sampled.current_noise] * 2)
    return rng.standard_normal((int(n_samples), 4)) * scale


@dataclass
class SensorModel:
    """The sensors of one run: :meth:`measure` turns the true state at sample k into measurements.

    Parameters
    ----------
    sampled
        The scenario's ``controller.sampled`` (``sample_time`` set).
    seed
        The scenario's disturbance seed (noise stream of the module docstring).
    n_samples
        Number of samples of the run (rows of the noise table).

    Examples
    --------
    >>> import numpy as np
    >>> s = SampledData(sample_time=0.01, encoder_counts=100)
    >>> m = SensorModel(s, seed=0, n_samples=3)
    >>> x2m, x3m = m.measure(0, x2=np.array([1.0, 2.0]), x3=np.array([0.5, 0.5]),
    ...                      phi=np.zeros(2))
    >>> (x2m * 0.01 * 100 / (2 * np.pi)).round(9).tolist(), x3m.tolist()   # whole counts
    ([1.0, 1.0], [0.5, 0.5])
    """

    sampled: SampledData
    seed: int
    n_samples: int
    noise: np.ndarray | None = field(init=False, repr=False)
    _prev: np.ndarray | None = field(init=False, default=None, repr=False)

    def __post_init__(self):
        self.noise = sensor_noise(self.sampled, seed=self.seed, n_samples=self.n_samples)

    @property
    def ideal(self) -> bool:
        """Whether every measurement is the true value (no encoder, resolution or noise)."""
        s = self.sampled
        return s.encoder_counts is None and s.current_resolution is None and self.noise is None

    def measure(self, k: int, *, x2: np.ndarray, x3: np.ndarray, phi: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
        """(x2 measured, x3 measured) at sample ``k`` (called once per sample, k = 0, 1, ...)."""
        s = self.sampled
        if s.encoder_counts is not None:
            c = encoder_counts(phi, s.encoder_counts)
            if self._prev is None or k == 0:
                self._prev = encoder_counts(phi - x2 * s.sample_time, s.encoder_counts)
            x2m = encoder_velocity(c, self._prev, counts=s.encoder_counts,
                                   sample_time=s.sample_time)
            self._prev = c
        else:
            x2m = np.array(x2, dtype=float)
        x3m = np.array(x3, dtype=float)
        if self.noise is not None:
            x2m = x2m + self.noise[k, 0:2]
            x3m = x3m + self.noise[k, 2:4]
        if s.current_resolution is not None:
            x3m = quantize_current(x3m, s.current_resolution)
        return x2m, x3m

    def describe(self) -> dict:
        """JSON-ready description for ``trace.meta["sensors"]``."""
        s = self.sampled
        return {"posture": "exact", "encoder_counts": s.encoder_counts,
                "current_resolution": s.current_resolution,
                "velocity_noise": s.velocity_noise, "current_noise": s.current_noise,
                "noise_stream": (None if self.noise is None else
                                 f"default_rng([{self.seed}, {SENSOR_STREAM:#x}])")}
