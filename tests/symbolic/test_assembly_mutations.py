"""Assembly mistakes seeded into the sources must make ``dsclab check`` exit 1.

Each mutation of :mod:`assembly_mutations` (the catalogue beside this file) is
injected into the source of a fresh copy of the package, and the real
``python -m dsclab.verify.cli check`` runs on that copy in a subprocess.  The
mistake is caught when the command exits 1 and names at least one check whose
result left the expected one.  An unmutated copy must exit 0: the control shows
that the harness itself passes clean code.

The fast run takes two mutations of each class, drawn by a seeded generator
(:data:`SEED`); the ``slow`` run takes the whole catalogue.  Runs go two at a
time (each ``dsclab check`` takes about half a minute).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest


def _load_catalogue():
    """Import the catalogue module beside this file (tests/ is not a package)."""
    name = "assembly_mutations"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module          # dataclasses look their module up while it executes
    spec.loader.exec_module(module)
    return module


am = _load_catalogue()

#: Seed of the draw of the fast selection (two per class).
SEED = 2010
#: Mutations per class in the fast run.
PER_KIND = 2
#: Subprocesses at a time (one per core).
WORKERS = 2

FAST = am.select(am.CATALOGUE, per_kind=PER_KIND, seed=SEED)
FAST_NAMES = {m.name for m in FAST}
SLOW = [m for m in am.CATALOGUE if m.name not in FAST_NAMES]


# --- the catalogue and the harness, without subprocesses ----------------------------------

def test_catalogue_has_at_least_two_mutations_of_each_class():
    counts = {kind: sum(m.kind == kind for m in am.CATALOGUE) for kind in am.KINDS}
    assert min(counts.values()) >= 2, counts
    assert {m.kind for m in am.CATALOGUE} == set(am.KINDS)
    assert len({m.name for m in am.CATALOGUE}) == len(am.CATALOGUE)


@pytest.mark.parametrize("mutation", am.CATALOGUE, ids=lambda m: m.name)
def test_mutation_old_text_occurs_exactly_once_in_the_current_source(mutation):
    """A stale catalogue entry fails here, naming the mutation, before any subprocess runs."""
    text = (am.REPO_ROOT / mutation.file).read_text(encoding="utf-8")
    assert mutation.old != mutation.new
    assert text.count(mutation.old) == 1, (
        f"catalogue is stale: {mutation.name!r} expects its old text exactly once in "
        f"{mutation.file}, found {text.count(mutation.old)}: {mutation.old!r}")


def test_the_fast_selection_is_seeded_and_takes_two_of_each_class():
    assert FAST == am.select(am.CATALOGUE, per_kind=PER_KIND, seed=SEED)
    assert sorted(m.kind for m in FAST) == sorted(am.KINDS * PER_KIND)


def test_the_copy_is_an_importable_package_with_its_data(tmp_path):
    root = am.copy_package(tmp_path)
    pkg = root / "dsclab"
    assert (pkg / "__init__.py").is_file()
    assert (pkg / "symbolic" / "controller.py").is_file()
    assert (pkg / "symbolic" / "expected.toml").is_file()          # package data
    assert any((pkg / "design" / "scenarios").glob("*.toml"))
    assert not list(pkg.rglob("__pycache__"))


def test_applying_a_mutation_edits_only_the_copy(tmp_path):
    mutation = am.CATALOGUE[0]
    root = am.copy_package(tmp_path)
    target = am.apply_mutation(mutation, root)
    assert target.is_relative_to(root)
    assert mutation.new in target.read_text(encoding="utf-8")
    assert mutation.old in (am.REPO_ROOT / mutation.file).read_text(encoding="utf-8")


def test_a_stale_mutation_is_reported_with_its_name(tmp_path):
    root = am.copy_package(tmp_path)
    stale = am.Mutation("chain wiring", "no-such-text", "symbolic/controller.py",
                        "this text is not in the file", "x", "demo")
    with pytest.raises(am.StaleMutationError, match="no-such-text.*occurs 0 times.*stale"):
        am.apply_mutation(stale, root)
    twice = am.Mutation("chain wiring", "ambiguous", "symbolic/controller.py", "import", "x",
                        "demo")
    with pytest.raises(am.StaleMutationError, match=r"occurs ([2-9]|\d\d+) times"):
        am.apply_mutation(twice, root)


def test_caught_by_reads_verdicts_and_differences():
    report = {"checks": [{"id": "a", "verdict": "holds", "expected": "holds"},
                         {"id": "b", "verdict": "error", "expected": "holds"},
                         {"id": "c", "verdict": "holds", "expected": "holds",
                          "differences": ["counterexample"]},
                         {"id": "d", "verdict": "holds", "expected": "holds",
                          "differences": []}]}
    assert am.caught_by(report) == ("b", "c")
    assert am.caught_by(None) == ()


# --- the real dsclab check on mutated copies ----------------------------------------------

@pytest.fixture(scope="module")
def outcomes(request, tmp_path_factory):
    """Run, two at a time, every mutation that the selected tests of this module ask for.

    The runs are started together on first use (so the two workers stay busy),
    and only for the tests that were selected (``-k``, ``-m``).
    """
    wanted = []
    for item in request.session.items:
        callspec = getattr(item, "callspec", None)
        if item.module is not request.module or callspec is None:
            continue
        if "mutation" in callspec.params and "outcomes" in item.fixturenames:
            wanted.append(callspec.params["mutation"])
        elif "control" in callspec.params:
            wanted.append(None)
    unique = list({_key(m): m for m in wanted}.values())
    done = am.run_many(unique, tmp_path_factory.mktemp("mutations"), workers=WORKERS)
    return {_key(o.mutation): o for o in done}


def _key(mutation):
    return None if mutation is None else mutation.name


def _describe(outcome) -> str:
    run = outcome.run
    tail = "" if run is None else run.stderr.strip()[-1500:]
    orphans = () if run is None else run.records_without_check
    return (f"{outcome.name}: exit {outcome.exit_status}, caught by {outcome.caught or 'nothing'}"
            f"{f', records without check {orphans}' if orphans else ''}"
            f"{'' if outcome.error is None else ', harness error ' + outcome.error}"
            f"{'' if run is None else f', {run.seconds:.0f} s'}\n{tail}")


@pytest.mark.parametrize("control", [None], ids=["unmutated"])
def test_unmutated_copy_exits_0(outcomes, control):
    """The control: the harness passes clean code, imported from the copy."""
    outcome = outcomes[control]
    assert outcome.error is None, _describe(outcome)
    assert outcome.run.report is not None, _describe(outcome)
    assert outcome.exit_status == 0 and not outcome.caught, _describe(outcome)
    assert all("/src/dsclab/" in Path(p).as_posix() for p in outcome.run.origin), outcome.run.origin


def _assert_caught(outcome):
    assert outcome.error is None, _describe(outcome)
    assert outcome.run.report is not None, f"stdout was not JSON: {_describe(outcome)}"
    assert outcome.exit_status == 1, _describe(outcome)
    assert outcome.caught, f"exit 1 but no check named: {_describe(outcome)}"


@pytest.mark.parametrize("mutation", FAST, ids=lambda m: m.name)
def test_seeded_assembly_mistake_is_caught(outcomes, mutation, record_property):
    """Two seeded mistakes per class: ``dsclab check`` exits 1 and names a check."""
    outcome = outcomes[mutation.name]
    record_property("caught_by", ",".join(outcome.caught))
    _assert_caught(outcome)


@pytest.mark.slow
@pytest.mark.parametrize("mutation", SLOW, ids=lambda m: m.name)
def test_every_assembly_mistake_is_caught(outcomes, mutation, record_property):
    """The rest of the catalogue (the fast selection runs above)."""
    outcome = outcomes[mutation.name]
    record_property("caught_by", ",".join(outcome.caught))
    _assert_caught(outcome)
