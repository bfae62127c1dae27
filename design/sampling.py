"""Sampled-data realism of a scenario's controller: sample time, sensors, delay.

A deployed controller runs the step that ``dsclab codegen`` emits once per
``sample_time`` on measurements that are quantized and noisy, and its output
may reach the motors one sample late.  These options of the scenario's
``[controller]`` table say how (all optional; none set is the ideal,
continuous-time controller of the paper):

``sample_time``
    the controller period T_s (s), a whole number of simulation steps ``dt``;
``encoder_counts``
    encoder counts per wheel revolution: the wheel velocities are measured as
    the count difference over one sample, 2π·Δcounts / (counts · T_s);
``current_resolution``
    current sensor resolution (A): the currents are rounded to its multiples;
``velocity_noise``, ``current_noise``
    standard deviations of Gaussian measurement noise (rad/s, A), drawn per
    sample from a generator seeded by the disturbance seed;
``delay``
    ``true``: one-sample computation delay, the u computed at sample k is
    applied over [t_{k+1}, t_{k+2}).

Examples
--------
>>> from dsclab.design.sampling import SampledData
>>> SampledData().enabled
False
>>> SampledData(sample_time=0.01, encoder_counts=2048).enabled
True
>>> SampledData(sample_time=0.0)
Traceback (most recent call last):
...
dsclab.design.errors.ScenarioError: controller.sample_time: expected a positive number, got 0.0
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from .errors import ScenarioError
from .params import check_number

__all__ = ["SampledData", "SAMPLING_FIELDS", "MAX_ENCODER_COUNTS", "SAMPLED_NOTE"]

#: The note a scenario with a sampled-data controller carries: the theory does not cover it.
SAMPLED_NOTE = ("Theorem 1 is stated for the continuous-time controller with exact "
                "measurements; a sampled-data run is numeric evidence only")

#: Largest encoder resolution accepted (counts per revolution).
MAX_ENCODER_COUNTS = 2**31 - 1


@dataclass(frozen=True)
class SampledData:
    """Controller period, sensor quantization and noise, computation delay (see module docstring).

    Examples
    --------
    >>> SampledData(sample_time=0.005, delay=True).to_dict()
    {'sample_time': 0.005, 'delay': True}
    """

    sample_time: float | None = None
    encoder_counts: int | None = None
    current_resolution: float | None = None
    velocity_noise: float = 0.0
    current_noise: float = 0.0
    delay: bool = False

    def __post_init__(self):
        for name in ("sample_time", "current_resolution"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, check_number(f"controller.{name}", value,
                                                            positive=True))
        counts = self.encoder_counts
        if counts is not None and (isinstance(counts, bool) or not isinstance(counts, int)
                                   or not 1 <= counts <= MAX_ENCODER_COUNTS):
            raise ScenarioError("controller.encoder_counts",
                                f"a positive integer (counts per revolution) up to "
                                f"{MAX_ENCODER_COUNTS}", counts)
        for name in ("velocity_noise", "current_noise"):
            object.__setattr__(self, name, check_number(f"controller.{name}",
                                                        getattr(self, name), nonneg=True))
        if not isinstance(self.delay, bool):
            raise ScenarioError("controller.delay", "true or false", self.delay)
        if self.sample_time is None:
            for f in fields(self)[1:]:
                if getattr(self, f.name) != f.default:
                    raise ScenarioError(f"controller.{f.name}", "no value without "
                                        "controller.sample_time (sensors and delay belong to a "
                                        "sampled-data controller)", getattr(self, f.name))

    @property
    def enabled(self) -> bool:
        """Whether the controller runs sampled (``sample_time`` is set)."""
        return self.sample_time is not None

    def to_dict(self) -> dict[str, Any]:
        """The fields that differ from their defaults (for the ``[controller]`` table)."""
        return {f.name: getattr(self, f.name) for f in fields(self)
                if getattr(self, f.name) != f.default}


#: Keys of the ``[controller]`` table that belong to :class:`SampledData`.
SAMPLING_FIELDS = tuple(f.name for f in fields(SampledData))
