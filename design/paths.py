"""The ``[reference]`` table of a scenario: a speed schedule or a path (placeholder, see issue 17).

Examples
--------
>>> ref, initial = reference_from_dict({"segments": [{"t_start": 0, "t_end": 1}]}, None)
>>> ref.end, initial
(1.0, None)
"""

from __future__ import annotations

from typing import Any, Mapping

from .errors import ScenarioError
from .schedule import Schedule
from .toml_input import check_table

__all__ = ["reference_from_dict", "REFERENCE_KINDS"]

#: Values of ``reference.kind``.
REFERENCE_KINDS = ("segments",)


def reference_from_dict(data: Mapping[str, Any], initial: Mapping[str, Any] | None):
    """The reference of a ``[reference]`` table, and the ``[initial]`` table to build with.

    Returns ``(reference, initial)``: a path reference fills ``initial.reference``
    with the path's pose at t = 0 when the file leaves it out.
    """
    if not isinstance(data, Mapping):
        raise ScenarioError("reference", "a table", type(data).__name__)
    kind = data.get("kind", "segments")
    if kind not in REFERENCE_KINDS:
        raise ScenarioError("reference.kind", f"one of {', '.join(map(repr, REFERENCE_KINDS))}",
                            kind)
    ref = check_table("reference", data, {"kind": False, "segments": True, "hold_last": False})
    schedule = Schedule.from_list(ref["segments"])
    return Schedule(schedule.segments, hold_last=ref.get("hold_last", False)), initial
