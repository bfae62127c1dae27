"""Discrete hypotheses of ``dsclab fit``: how the paper's simulation was integrated and disturbed.

A hypothesis fixes what a continuous fit cannot vary: the integrator and its
step, whether the Section IV disturbance was on, and how long each noise draw
was held.  The default set ships as ``data/fit_hypotheses.toml`` (with comments
on every field); ``--hypotheses FILE`` reads the same format::

    [[hypothesis]]
    name = "euler-1ms-clean"
    integrator = "euler"        # "rk4", "euler" or "adaptive"
    dt = 0.001
    disturbance = false
    hold = 0.001                # only read with disturbance = true

Examples
--------
>>> hs = default_hypotheses()
>>> hs[0].name, hs[0].integrator, hs[0].dt, hs[0].disturbance
('rk4-0.5ms-noise', 'rk4', 0.0005, True)
>>> from dsclab.design.scenario import Scenario
>>> s = next(h for h in hs if h.name == 'euler-1ms-clean').apply(Scenario.load('paper'))
>>> s.simulation.integrator, s.disturbance.active
('euler', False)
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from pathlib import Path

from ....design.errors import ScenarioError
from ....design.scenario import Scenario
from ....design.toml_input import check_table, read_toml

__all__ = ["Hypothesis", "default_hypotheses", "load_hypotheses", "DEFAULT_FILE",
           "INTEGRATORS", "MAX_HYPOTHESES"]

#: The shipped default set.
DEFAULT_FILE = Path(__file__).resolve().parent.parent / "data" / "fit_hypotheses.toml"
#: Integrators a hypothesis may name.
INTEGRATORS = ("rk4", "euler", "adaptive")
#: At most this many hypotheses per file (each costs a fit).
MAX_HYPOTHESES = 32
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]{0,39}")
_MIN_DT, _MAX_DT = 1e-5, 0.05


@dataclass(frozen=True)
class Hypothesis:
    """One way the paper's run may have been simulated.

    Attributes
    ----------
    name : str
        Identifier (letters, digits, ``- _ . +``; at most 40 characters).
    integrator : str
        ``'rk4'``, ``'euler'`` or ``'adaptive'``.
    dt : float
        Step (s); 0.1 s is a whole number of steps.
    disturbance : bool
        Section IV's Gaussian disturbance on or off.
    hold : float
        Seconds each noise draw is held (read with ``disturbance``).
    description : str
        Free text (shown escaped).
    """

    name: str
    integrator: str
    dt: float
    disturbance: bool
    hold: float = 0.001
    description: str = ""

    def __post_init__(self):
        where = f"hypothesis {self.name!r}" if isinstance(self.name, str) else "hypothesis"
        if not isinstance(self.name, str) or not _NAME.fullmatch(self.name):
            raise ScenarioError("hypothesis.name", "1-40 letters, digits or - _ . + "
                                "(starting with a letter or digit)", self.name)
        if self.integrator not in INTEGRATORS:
            raise ScenarioError(f"{where}.integrator", " or ".join(map(repr, INTEGRATORS)),
                                self.integrator)
        for key in ("dt", "hold"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v <= 0:
                raise ScenarioError(f"{where}.{key}", "a positive number of seconds", v)
            object.__setattr__(self, key, float(v))
        if not _MIN_DT <= self.dt <= _MAX_DT:
            raise ScenarioError(f"{where}.dt", f"a step between {_MIN_DT:g} and {_MAX_DT:g} s",
                                self.dt)
        steps = 0.1 / self.dt
        if abs(steps - round(steps)) > 1e-6 * steps:
            raise ScenarioError(f"{where}.dt", "a step that divides 0.1 s", self.dt)
        if not isinstance(self.disturbance, bool):
            raise ScenarioError(f"{where}.disturbance", "true or false", self.disturbance)
        if not isinstance(self.description, str) or len(self.description) > 200:
            raise ScenarioError(f"{where}.description", "a string of at most 200 characters",
                                self.description)

    @property
    def fixed_step(self) -> bool:
        """Whether the fit can differentiate it (RK4 or Euler)."""
        return self.integrator != "adaptive"

    def apply(self, scenario: Scenario) -> Scenario:
        """``scenario`` simulated under this hypothesis."""
        s = scenario.with_simulation(integrator=self.integrator, dt=self.dt)
        s = s.with_noise(self.disturbance)
        if self.disturbance:
            s = s.replace(disturbance=dataclasses.replace(s.disturbance, hold=self.hold))
        return s

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def load_hypotheses(path: str | Path) -> list[Hypothesis]:
    """The ``[[hypothesis]]`` tables of a TOML file.

    Raises
    ------
    ScenarioError
        One line naming the file or the field: a file that does not parse, no
        hypothesis, more than :data:`MAX_HYPOTHESES`, an unknown key, a bad value,
        a repeated name.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / 'h.toml'
    >>> _ = f.write_text('[[hypothesis]]\\nname = "e"\\nintegrator = "euler"\\ndt = 0.03\\n'
    ...                  'disturbance = false\\n')
    >>> load_hypotheses(f)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    dsclab.design.errors.ScenarioError: hypothesis 'e'.dt: expected a step that divides 0.1 s, got 0.03
    """
    doc = read_toml(path, what="a hypotheses file")
    check_table(str(path), doc, {"hypothesis": True})
    items = doc["hypothesis"]
    if not isinstance(items, list) or not items:
        raise ScenarioError(f"{path}: hypothesis", "an array of [[hypothesis]] tables", items)
    if len(items) > MAX_HYPOTHESES:
        raise ScenarioError(f"{path}: hypothesis", f"at most {MAX_HYPOTHESES} hypotheses",
                            detail=f"{len(items)} given")
    out: list[Hypothesis] = []
    for i, item in enumerate(items):
        if not isinstance(item, dict):
            raise ScenarioError(f"hypothesis[{i}]", "a table", item)
        check_table(f"hypothesis[{i}]", item, {"name": True, "integrator": True, "dt": True,
                                               "disturbance": True, "hold": False,
                                               "description": False})
        h = Hypothesis(**item)
        if any(o.name == h.name for o in out):
            raise ScenarioError(f"hypothesis[{i}].name", "a name not used before", h.name)
        out.append(h)
    return out


def default_hypotheses() -> list[Hypothesis]:
    """The shipped default set (:data:`DEFAULT_FILE`)."""
    return load_hypotheses(DEFAULT_FILE)
