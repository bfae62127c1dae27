"""User text reaches the report notebook only as a string literal, never as code.

The one user string the notebook's code sees is the scenario argument (a
built-in name or a file path), injected as ``SCENARIO = <repr>``; the scenario's
name, description and assumptions are read at run time by ``Scenario.load`` and
never written into a cell's source.
"""

import ast

from hypothesis import given, settings
from hypothesis import strategies as st

from dsclab.design import Scenario
from dsclab.verify.report import build as reporting
from dsclab.verify.report.build import notebook_for

HOSTILE_ARGS = ["x'); import os; os.system('echo pwned'); ('", 'a"""b\'\'\'c', "a\\'b\\",
                "line\nimport os", "\\N{BULLET} \\x41 {SCENARIO} %(x)s", "\udcff\x00\u202e",
                "scen\u2028ario.toml", "#", "'''"]


def _injected(nb) -> str:
    return next(c.source for c in nb.cells
                if "injected-parameters" in c.metadata.get("tags", []))


def _is_one_literal_assignment(source: str, value: str) -> bool:
    tree = ast.parse(source)
    if len(tree.body) != 1 or not isinstance(tree.body[0], ast.Assign):
        return False
    node = tree.body[0]
    return ([t.id for t in node.targets if isinstance(t, ast.Name)] == ["SCENARIO"]
            and isinstance(node.value, ast.Constant) and node.value.value == value)


def test_hostile_scenario_arguments_are_one_literal():
    nb = notebook_for("paper")
    for arg in HOSTILE_ARGS:
        assert _is_one_literal_assignment(_injected(notebook_for(arg)), arg), arg
    assert _is_one_literal_assignment(_injected(nb), "paper")


@settings(derandomize=True, max_examples=30, deadline=None)
@given(st.text(max_size=40))
def test_any_scenario_argument_is_one_literal(arg):
    assert _is_one_literal_assignment(_injected(notebook_for(arg)), arg)


def test_name_description_and_assumptions_never_reach_a_cell_source(tmp_path):
    marker = "dsc_evil_marker"
    base = Scenario.load("paper")
    hostile = base.replace(name=f"{marker}'); import os; ('", description=f"{marker}\n# %%",
                           assumptions=(f"{marker} \"\"\"",))
    arg, name = reporting._scenario_arg(hostile, tmp_path)
    assert name == hostile.name and marker not in arg       # a file path, not the name
    nb = notebook_for(arg)
    assert all(marker not in c.source for c in nb.cells)
    assert _is_one_literal_assignment(_injected(nb), arg)
