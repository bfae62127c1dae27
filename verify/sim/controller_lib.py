"""Load a controller library written by ``dsclab codegen`` back into the simulator.

``dsclab codegen`` compiles ``dsc_controller_step`` together with
``dsc_controller_info`` (what the library was built with: gains and sample
period when compiled in, and the discretization).  :func:`load_controller_library`
opens the shared library with ``casadi.external`` and adapts the step to the
runtime-gains signature of
:func:`dsclab.design.discrete.controller_step_function`, so that
:func:`dsclab.design.discrete.sampled_step_function` runs exactly the
binary a user deploys.

Examples
--------
>>> load_controller_library("no/such/libdsc.so")  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
dsclab.design.errors.ScenarioError: --controller-lib: expected a shared library ... (file not found)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

from ...design.codegen import ABI_EXTERNAL
from ...design.discrete import DISCRETIZATIONS
from ...design.errors import ScenarioError
from ...design.params import Gains
from ...design.scenario import Scenario

__all__ = ["ControllerLibrary", "load_controller_library"]

_EXPECTED = "a shared library written by dsclab codegen (libdsc.so, built by make)"


@dataclass(frozen=True)
class ControllerLibrary:
    """A compiled controller step loaded from disk.

    Attributes
    ----------
    path : Path
        The shared library.
    step : casadi.Function
        ``(x1, x2, x3, ref, xc, gains, h) -> (u, xc_next, S1, S13, S2, S3, xbar2, xbar3)``;
        with baked gains the ``gains`` and ``h`` inputs are accepted and ignored.
    discretization : str
        ``"euler"`` or ``"rk4"``.
    gains : numpy.ndarray or None
        The compiled-in gains, or None when they are a runtime input.
    h : float or None
        The compiled-in sample period (s), or None.
    limits : tuple or None
        ``(u_max, freeze)`` compiled in (``u_max`` None: no clamp), or None for a
        library written before the info function reported them.
    """

    path: Path
    step: ca.Function
    discretization: str
    gains: np.ndarray | None
    h: float | None
    limits: tuple | None = None

    def check_scenario(self, scenario: Scenario) -> None:
        """Raise :class:`ScenarioError` unless ``scenario`` runs the way the library was built."""
        if scenario.simulation.discretization != self.discretization:
            raise ScenarioError("simulation.discretization",
                                f"{self.discretization!r}, the discretization compiled into "
                                f"{self.path.name} (use --discretization {self.discretization})",
                                scenario.simulation.discretization)
        if self.h is not None and not np.isclose(scenario.simulation.dt, self.h,
                                                 rtol=1e-12, atol=0.0):
            raise ScenarioError("simulation.dt", f"{self.h!r}, the sample period compiled into "
                                f"{self.path.name}", scenario.simulation.dt)
        if self.limits is not None:
            u_max, freeze = self.limits
            want = scenario.actuator.u_max
            same = (u_max is None and want is None) or (
                u_max is not None and want is not None
                and np.allclose(u_max, want, rtol=1e-12, atol=0.0))
            if not same:
                raise ScenarioError("actuator.u_max", f"{'none' if u_max is None else list(u_max)}"
                                    f", the voltage limits compiled into {self.path.name} "
                                    "(regenerate it from this scenario)",
                                    "none" if want is None else list(want))
            if freeze != scenario.actuator.freeze_adaptation:
                raise ScenarioError("actuator.freeze_adaptation", f"{str(freeze).lower()}, as "
                                    f"compiled into {self.path.name}",
                                    scenario.actuator.freeze_adaptation)
        if self.gains is not None:
            mine = scenario.gains.vector()
            for name, a, b in zip(Gains.names(), self.gains, mine):
                if not np.isclose(a, b, rtol=1e-12, atol=0.0):
                    raise ScenarioError(f"gains.{name}", f"{a!r}, the value compiled into "
                                        f"{self.path.name} (regenerate with --gains runtime "
                                        "to vary gains)", float(b))


def load_controller_library(path: str | Path) -> ControllerLibrary:
    """Open ``path`` (built from ``dsclab codegen`` output) as a :class:`ControllerLibrary`.

    Raises
    ------
    ScenarioError
        When the file is missing or is not a dsclab controller library
        (one line, field ``--controller-lib``).
    """
    return _load(str(Path(path).resolve()))


@lru_cache(maxsize=8)
def _load(path: str) -> ControllerLibrary:
    p = Path(path)
    if not p.is_file():
        raise ScenarioError("--controller-lib", _EXPECTED, str(p.name), detail="file not found")
    _check_abi(p)
    try:
        ext = ca.external("dsc_controller_step", path)
        info = ca.external("dsc_controller_info", path)()
    except RuntimeError:
        raise ScenarioError("--controller-lib", _EXPECTED, str(p.name),
                            detail="no dsc_controller_step/dsc_controller_info in it") from None
    code = int(float(info["discretization"]))
    names = {v: k for k, v in DISCRETIZATIONS.items()}
    if code not in names:
        raise ScenarioError("--controller-lib", _EXPECTED, str(p.name),
                            detail=f"unknown discretization code {code}")
    g = np.asarray(info["gains"]).ravel()
    h = float(info["h"])
    baked = not np.isnan(h)
    if baked:  # adapt to the runtime signature; gains and h are compiled in
        args = [ca.MX.sym(ext.name_in(i), ext.size1_in(i)) for i in range(ext.n_in())]
        gains, hh = ca.MX.sym("gains", g.size), ca.MX.sym("h")
        step = ca.Function("dsc_controller_step_lib", [*args, gains, hh], ext(*args),
                           [*ext.name_in(), "gains", "h"], ext.name_out())
    else:
        step = ext
    limits = None
    if "u_max" in info:   # libraries from before the limits existed do not say
        u = np.asarray(info["u_max"]).ravel()
        limits = (None if np.isnan(u).all() else tuple(float(x) for x in u),
                  bool(float(info["freeze"])))
    return ControllerLibrary(p, step, names[code], g if baked else None, h if baked else None,
                             limits)


def _check_abi(p: Path) -> None:
    """Refuse a library whose casadi_int / casadi_real are not what casadi.external reads.

    ``casadi.external`` reads the sparsity patterns as 64-bit integers and the values as
    doubles; a ``--int int32`` or ``--real float`` library would be misread (a crash).
    A library without ``dsc_controller_abi`` (written before it existed) is let through.
    """
    import ctypes

    try:
        lib = ctypes.CDLL(str(p))
    except OSError as exc:
        raise ScenarioError("--controller-lib", _EXPECTED, str(p.name),
                            detail=str(exc).split(":")[-1].strip()) from None
    abi = getattr(lib, "dsc_controller_abi", None)
    if abi is None:
        return
    abi.restype, abi.argtypes = ctypes.c_int, []
    got = int(abi())
    if got != ABI_EXTERNAL:
        raise ScenarioError("--controller-lib", "a library built with --real double --int int64",
                            str(p.name), detail=f"this one has a {got // 100}-byte casadi_int "
                                                f"and a {got % 100}-byte casadi_real")
