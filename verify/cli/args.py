"""What the ``dsclab`` subcommands share: the one-line-error parser, the run options, argument types.

Each returns an ``argparse`` type whose error is one line, ``expected WHAT, got 'TEXT'``.

Examples
--------
>>> positive_int("n")("3")
3
>>> positive_float("dt")("-1")
Traceback (most recent call last):
...
argparse.ArgumentTypeError: expected a positive number (seconds), got '-1'
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from typing import Callable

__all__ = ["Parser", "HelpFormatter", "add_scenario_option", "add_run_options",
           "check_scenario_reference", "scenario_from_args",
           "add_budget_options", "number", "positive_int", "nonneg_int", "positive_float",
           "nonneg_float", "size", "seconds", "wants_progress"]


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Each default stated once: appended to an option's help unless the help already says
    it, and never for an option without a value of its own (``None``) or a flag (an
    option that takes no argument: ``store_true``, ``store_const``).

    Examples
    --------
    >>> p = Parser(prog="x")
    >>> _ = p.add_argument("--n", type=int, default=3, help="count")
    >>> _ = p.add_argument("--seed", type=int, default=None, help="seed (default: the scenario's)")
    >>> _ = p.add_argument("--fast", action="store_true", help="go fast")
    >>> text = " ".join(p.format_help().split())
    >>> "count (default: 3)" in text, "(default: None)" in text, text.count("(default")
    (True, False, 2)
    """

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "(default" in text or action.default is None or action.nargs == 0:
            return text
        return super()._get_help_string(action)


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2) instead of usage dumps, and :class:`HelpFormatter`."""

    def __init__(self, *args, formatter_class=HelpFormatter, **kwargs):
        super().__init__(*args, formatter_class=formatter_class, **kwargs)

    def error(self, message: str):  # noqa: D401 (argparse API)
        self.exit(2, f"{self.prog}: error: {message}\n")

    def _print_message(self, message, file=None):
        # argparse swallows OSError here; a closed pipe must reach main() (exit 141)
        if message:
            (file if file is not None else sys.stderr).write(message)

    def parse_args(self, args=None, namespace=None):
        """As argparse, then refuse a NUL byte in any option value (no path or name holds one)."""
        parsed = super().parse_args(args, namespace)
        for key, value in vars(parsed).items():
            values = value if isinstance(value, (list, tuple)) else [value]
            if any(isinstance(v, (str, os.PathLike)) and "\0" in os.fspath(v) for v in values):
                self.error(f"argument --{key.replace('_', '-')}: expected a value without NUL "
                           "bytes")
        return parsed


def add_scenario_option(p: argparse.ArgumentParser, *, budget: bool = True) -> None:
    """``--scenario paper|FILE.toml``, spelled the same by every command that loads one,
    and (``budget``) the work budgets of :func:`add_budget_options`."""
    from ...design.scenario import BUILTIN_SCENARIOS
    p.add_argument("--scenario", default="paper", metavar="paper|FILE.toml",
                   help="built-in scenario (%s) or a scenario TOML file"
                        % ", ".join(BUILTIN_SCENARIOS))
    p.add_argument("--allow", action="store_true",
                   help="run a path reference that fails Assumption 3 along the path (v_r <= 0, "
                        "or |omega_r| above reference.omega_max), with a warning on stderr "
                        "instead of exit 2")
    if budget:
        add_budget_options(p)


def check_scenario_reference(scenario, args, *, stderr=None):
    """Assumption 3 along a path reference over the run (:mod:`dsclab.design.reference_check`).

    A failing path raises :class:`~dsclab.design.reference_check.PathAssumptionError`
    (a ScenarioError: exit 2 with its one line) unless ``args.allow``; then the
    line is printed on ``stderr`` as a warning and the scenario is returned.
    A speed schedule (``kind = "segments"``) is exempt.

    Examples
    --------
    >>> import io
    >>> from types import SimpleNamespace
    >>> from dsclab.design.scenario import Scenario
    >>> from dsclab.design.paths import Lemniscate
    >>> s = Scenario.load("figure8")
    >>> check_scenario_reference(s, SimpleNamespace(allow=False)) is s
    True
    >>> fast = s.replace(reference=Lemniscate(a=2.0, period=10.0, center=(2.0, 2.0)))
    >>> check_scenario_reference(fast, SimpleNamespace(allow=False))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    dsclab.design.reference_check.PathAssumptionError: reference: |omega_r| = ... (--allow runs it anyway)
    >>> err = io.StringIO()
    >>> check_scenario_reference(fast, SimpleNamespace(allow=True), stderr=err) is fast
    True
    >>> err.getvalue().startswith("dsclab: warning: reference: |omega_r|")
    True
    """
    from ...design.reference_check import PathAssumptionError, check_reference
    result = check_reference(scenario.reference, scenario.simulation.duration)
    if result.ok:
        return scenario
    if not getattr(args, "allow", False):
        raise PathAssumptionError(result, hint="--allow runs it anyway")
    print(f"dsclab: warning: {result.message} (running it: --allow)",
          file=sys.stderr if stderr is None else stderr)
    return scenario


def scenario_from_args(args, *, ignores: str | None = None):
    """The scenario of ``--scenario``, its path reference checked (:func:`check_scenario_reference`).

    ``ignores``: the command's name when its study models neither actuator limits
    nor a sampled-data controller (the linearization, Theorem 1, the tuner, the fit);
    a scenario that sets them then gets a one-line warning saying so.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> scenario_from_args(SimpleNamespace(scenario="figure8", allow=False)).name
    'figure8'
    """
    from ...design.scenario import Scenario
    scenario = check_scenario_reference(Scenario.load(args.scenario), args)
    if ignores:
        _warn_ignored(scenario, ignores)
    return scenario


#: What a study leaves out of the scenario, by the scenario feature: the warning's wording.
_IGNORED = {"actuator": ("[actuator] limits", lambda s: s.actuator.active),
            "sampled": ("sampled-data controller (controller.sample_time)",
                        lambda s: s.controller.sampled.enabled)}


def _warn_ignored(scenario, what: str) -> None:
    """Warn (one line) when the scenario has a feature the command's study leaves out."""
    import warnings

    from ...design.errors import DsclabWarning
    left = [label for label, has in _IGNORED.values() if has(scenario)]
    if left:
        warnings.warn(DsclabWarning(f"{what} studies the loop without the scenario's "
                                    + " and ".join(left)), stacklevel=3)


def add_budget_options(p: argparse.ArgumentParser) -> None:
    """``--max-memory SIZE``, ``--max-runs N``, ``--max-time DURATION``: the budgets of
    :mod:`dsclab.verify.sim.budget`, which ``dsclab`` sets around the whole command.

    Examples
    --------
    >>> p = Parser(prog="x"); add_budget_options(p)
    >>> a = p.parse_args(["--max-memory", "512M", "--max-runs", "10"])
    >>> a.max_memory, a.max_runs, a.max_time
    (536870912, 10, None)
    """
    from ..sim.budget import MAX_MEMORY, MAX_RUNS, MAX_SECONDS, format_bytes, format_seconds
    p.add_argument("--max-memory", type=size("max-memory"), default=None, metavar="SIZE",
                   help="refuse work whose arrays would exceed SIZE (2G, 512M, bytes) "
                        f"(default: {format_bytes(MAX_MEMORY)})")
    p.add_argument("--max-runs", type=positive_int("max-runs"), default=None, metavar="N",
                   help=f"refuse a study of more than N runs (default: {MAX_RUNS})")
    p.add_argument("--max-time", type=seconds("max-time"), default=None, metavar="DURATION",
                   help="refuse work estimated to take longer (90s, 30m, 2h) "
                        f"(default: {format_seconds(MAX_SECONDS).removeprefix('about ')})")


def add_run_options(p: argparse.ArgumentParser) -> None:
    """``--scenario`` and ``--progress``, as the commands that run a scenario spell them."""
    add_scenario_option(p)
    p.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                   help="progress bar on stderr (default: auto = when stderr is a terminal)")


def number(kind: type, check: Callable[[float], bool], what: str, *, name: str | None = None):
    """An argparse type: ``kind(text)`` that passes ``check``, else ``expected {what}``."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not check(value):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return value
    parse.__name__ = name or what
    return parse


def positive_int(name: str = "integer"):
    """An integer ≥ 1."""
    return number(int, lambda v: v >= 1, "a positive integer", name=name)


def nonneg_int(name: str = "integer"):
    """An integer ≥ 0 (e.g. a seed)."""
    return number(int, lambda v: v >= 0, "a non-negative integer", name=name)


def positive_float(name: str = "number", *, unit: str = " (seconds)"):
    """A finite number > 0."""
    return number(float, lambda v: math.isfinite(v) and v > 0,
                  f"a positive number{unit}", name=name)


def nonneg_float(name: str = "number", *, unit: str = " (seconds)"):
    """A finite number ≥ 0."""
    return number(float, lambda v: math.isfinite(v) and v >= 0,
                  f"a non-negative number{unit}", name=name)


def size(name: str = "size"):
    """A byte count such as ``2G``, ``512M``, ``1.5GiB`` or ``1000000`` (powers of 1024).

    Examples
    --------
    >>> size()("2G")
    2147483648
    >>> size()("2X")
    Traceback (most recent call last):
    ...
    argparse.ArgumentTypeError: expected a size such as 2G, 512M or a number of bytes, got '2X'
    """
    from ..sim.budget import parse_size
    return _argument_type(parse_size, name)


def seconds(name: str = "duration"):
    """A duration such as ``90``, ``90s``, ``30m`` or ``2h``, in seconds.

    Examples
    --------
    >>> seconds()("2h")
    7200.0
    """
    from ..sim.budget import parse_seconds
    return _argument_type(parse_seconds, name)


def _argument_type(parser: Callable[[str], float], name: str):
    """``parser`` as an argparse type: its one-line ``ValueError`` becomes argparse's error."""
    def parse(text: str):
        try:
            return parser(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    parse.__name__ = name
    return parse


def wants_progress(args) -> bool:
    """``--progress on|off|auto`` (auto: when stderr is a terminal); absent counts as auto.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> wants_progress(SimpleNamespace(progress="on")), wants_progress(SimpleNamespace(progress="off"))
    (True, False)
    """
    mode = getattr(args, "progress", "auto")
    return mode == "on" or (mode == "auto" and sys.stderr.isatty())
