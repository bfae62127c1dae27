"""Exceptions of :mod:`dsclab.design`.

Examples
--------
>>> issubclass(ScenarioError, ValueError)
True
"""

from __future__ import annotations

__all__ = ["ScenarioError", "DsclabWarning", "CompilerWarning"]


class ScenarioError(ValueError):
    """A scenario, parameter or gain value is invalid.

    The message is one line that names the offending field (dotted path, as in
    the TOML file) and what was expected.

    Examples
    --------
    >>> str(ScenarioError('gains.k1', 'a positive number', -1))
    'gains.k1: expected a positive number, got -1'
    """

    def __init__(self, field: str, expected: str, got: object = None, *, detail: str | None = None):
        self.field = field
        self.expected = expected
        msg = f"{field}: expected {expected}"
        if got is not None:
            msg += f", got {got!r}"
        if detail:
            msg += f" ({detail})"
        super().__init__(msg)


class DsclabWarning(UserWarning):
    """Base class of dsclab's own warnings (turned into errors in the test suite)."""


class CompilerWarning(DsclabWarning):
    """No C compiler was found; CasADi's virtual machine is used instead."""
