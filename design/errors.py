"""Exceptions of :mod:`dsclab.design`.

Examples
--------
>>> issubclass(ScenarioError, ValueError), issubclass(BudgetError, ScenarioError)
(True, True)
"""

from __future__ import annotations

__all__ = ["ScenarioError", "BudgetError", "OutputError", "DsclabWarning", "CompilerWarning"]


#: Longest shown ``got`` value of a :class:`ScenarioError` (characters of its repr).
_MAX_GOT = 120


class ScenarioError(ValueError):
    """A scenario, parameter or gain value is invalid.

    The message is one line that names the offending field (dotted path, as in
    the TOML file) and what was expected.

    Examples
    --------
    >>> str(ScenarioError('gains.k1', 'a positive number', -1))
    'gains.k1: expected a positive number, got -1'
    >>> len(str(ScenarioError('name', 'a string', 'x' * 10**6))) < 200
    True
    """

    def __init__(self, field: str, expected: str, got: object = None, *, detail: str | None = None):
        self.field = field
        self.expected = expected
        msg = f"{field}: expected {expected}"
        if got is not None:
            shown = repr(got)
            if len(shown) > _MAX_GOT:   # one line stays readable whatever the input
                shown = f"{shown[:_MAX_GOT - 1]}… ({len(shown)} characters)"
            msg += f", got {shown}"
        if detail:
            msg += f" ({detail})"
        super().__init__(msg)


class BudgetError(ScenarioError):
    """A requested piece of work exceeds a documented budget (memory, runs, samples, time).

    Raised *before* anything is allocated or run.  The message names the field or
    option that sets the size, the estimated figure, the budget and the option
    that raises it.  It is a :class:`ScenarioError`, so the command line reports it
    in one line with exit status 2.

    Examples
    --------
    >>> str(BudgetError('simulation.dt', 'a trace of at most 2 GiB', '480 GB (6e+10 steps x 35 rows x 8 B)',
    ...                 raise_with='--max-memory'))
    'simulation.dt: expected a trace of at most 2 GiB, got 480 GB (6e+10 steps x 35 rows x 8 B); --max-memory raises the budget'
    """

    def __init__(self, field: str, expected: str, estimate: str, *, raise_with: str):
        self.estimate, self.raise_with = estimate, raise_with
        ScenarioError.__init__(self, field, expected)
        self.args = (f"{field}: expected {expected}, got {estimate}; {raise_with} raises the budget",)

    def __str__(self) -> str:
        return self.args[0]


class OutputError(OSError):
    """An output location cannot be used: it is a file, read-only, or cannot be created.

    One line naming the path and what went wrong; the command line exits with status 2.

    Examples
    --------
    >>> str(OutputError('out/x', 'is a file, not a directory'))
    'out/x: is a file, not a directory'
    """

    def __init__(self, path, problem: str):
        self.path, self.problem = str(path), problem
        super().__init__(f"{path}: {problem}")

    def __str__(self) -> str:
        return f"{self.path}: {self.problem}"


class DsclabWarning(UserWarning):
    """Base class of dsclab's own warnings (turned into errors in the test suite)."""


class CompilerWarning(DsclabWarning):
    """No C compiler was found; CasADi's virtual machine is used instead."""
