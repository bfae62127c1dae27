"""What ``dsclab check`` expects of each check, read from ``symbolic/expected.toml``.

The expected results live in their own reviewed file, not next to the checks
they judge: per check id the verdict and, where there is one, the condition,
the corrected form and the counterexample.

Examples
--------
>>> expected_for('eq11').verdict.value
'holds'
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Mapping

from .checking import Verdict

__all__ = ["EXPECTED_FILE", "Expected", "ExpectedFileError", "load_expected", "expected_for"]

#: The reviewed file of expected results, shipped with the package.
EXPECTED_FILE = Path(__file__).with_name("expected.toml")


class ExpectedFileError(ValueError):
    """The expected-results file is missing, does not parse or has a bad entry."""


@dataclass(frozen=True)
class Expected:
    """The expected result of one check.

    Examples
    --------
    >>> Expected('x', Verdict.HOLDS).verdict.value
    'holds'
    """

    id: str
    verdict: Verdict
    condition: str | None = None
    corrected: str | None = None
    counterexample: Mapping[str, float] | None = None


@lru_cache(maxsize=4)
def load_expected(path: Path = EXPECTED_FILE) -> dict[str, Expected]:
    """Every record of ``path``, by check id.

    Raises
    ------
    ExpectedFileError
        One line naming the file and what is wrong.
    """
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ExpectedFileError(f"{path}: cannot read the expected results: {exc}") from None
    out = {}
    for cid, rec in data.items():
        if not isinstance(rec, dict) or "verdict" not in rec:
            raise ExpectedFileError(f"{path}: [{cid}]: expected a table with a 'verdict'")
        try:
            verdict = Verdict(rec["verdict"])
        except ValueError:
            raise ExpectedFileError(f"{path}: [{cid}].verdict: expected one of "
                                    + ", ".join(v.value for v in Verdict)
                                    + f", got {rec['verdict']!r}") from None
        out[cid] = Expected(cid, verdict, rec.get("condition"), rec.get("corrected"),
                            rec.get("counterexample"))
    return out


def expected_for(cid: str) -> Expected | None:
    """The expected record of check ``cid`` (None when the file has none)."""
    return load_expected().get(cid)
