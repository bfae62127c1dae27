"""Assembly mistakes seeded into a copy of dsclab's sources, judged by the real ``dsclab check``.

A derivation check that reads its own retyped copy of an equation cannot see
a mistake in the controller the simulator actually runs.  This module keeps a
catalogue of such mistakes -- realistic edits a developer could make while
assembling the chain of :mod:`dsclab.symbolic.controller` or one of the
``eq*_`` functions it calls -- and a harness that injects one into the
*source* of a throw-away copy of the package and runs ``python -m
dsclab.verify.cli check --format json`` on that copy in a subprocess.

A mutation is *caught* when ``dsclab check`` exits 1 and at least one check's
verdict differs from its expected verdict (or the check reports
``differences``); the checks that did so are recorded.

Mutation classes (:data:`KINDS`):

``component swap``
    two components of a vector signal exchanged (rows of the chain, entries
    of a returned Matrix, blocks of the plant);
``error-surface sign``
    one error surface, or one component of it, with the wrong sign;
``chain wiring``
    a chain entry fed by the wrong signal or component;
``alternative-law sign``
    the robustifying terms of Remark 6's e-modification and projection laws
    with a wrong sign, condition or error norm.

Script mode runs the whole catalogue (two subprocesses at a time) and prints
the Markdown table of the README::

    python -m tests.symbolic.assembly_mutations --table
    python tests/symbolic/assembly_mutations.py --table --only swap-S2-rows

The module has no relative imports and only needs the standard library and
NumPy, so it runs both as a script and as an import of the test module.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np

__all__ = [
    "KINDS", "Mutation", "CATALOGUE", "StaleMutationError", "CopyImportError", "CheckRun",
    "Outcome", "REPO_ROOT", "copy_package", "apply_mutation", "run_check", "run_mutation",
    "run_many", "select", "caught_by", "markdown_table", "main",
]

#: The repository root: the folder of ``pyproject.toml`` (two levels above this file).
REPO_ROOT = Path(__file__).resolve().parents[2]

#: The mutation classes, in the order of the README's table.
KINDS = ("component swap", "error-surface sign", "chain wiring", "alternative-law sign")

#: Seconds one ``dsclab check`` subprocess may take before it is killed (it takes ~30 s).
CHECK_TIMEOUT = 900.0


@dataclass(frozen=True)
class Mutation:
    """One textual edit of one source file: ``old`` (occurring exactly once) becomes ``new``.

    Examples
    --------
    >>> m = Mutation("chain wiring", "demo", "symbolic/filters.py", "a", "b", "a read as b")
    >>> m.kind, m.file
    ('chain wiring', 'symbolic/filters.py')
    """

    kind: str
    name: str
    file: str          # relative to the repository root, as in the source tree
    old: str
    new: str
    mistake: str       # the developer's mistake in words


def _m(kind: str, name: str, file: str, old: str, new: str, mistake: str) -> Mutation:
    return Mutation(kind, name, file, old, new, mistake)


_CHAIN = "symbolic/controller.py"
_SWAP, _SIGN, _WIRE, _ALT = KINDS

#: Every seeded assembly mistake, by class.
CATALOGUE: tuple[Mutation, ...] = (
    # --- component swap ------------------------------------------------------------------
    _m(_SWAP, "swap-S2-rows", _CHAIN,
       '(sg.S21, S2[0], "eq17"), (sg.S22, S2[1], "eq17")',
       '(sg.S21, S2[1], "eq17"), (sg.S22, S2[0], "eq17")',
       "S21 and S22 take each other's component of (17)"),
    _m(_SWAP, "swap-xbar3-rows", _CHAIN,
       '(sg.xbar31, xbar3[0], "eq21"), (sg.xbar32, xbar3[1], "eq21")',
       '(sg.xbar31, xbar3[1], "eq21"), (sg.xbar32, xbar3[0], "eq21")',
       "x̄31 and x̄32 take each other's component of (21)"),
    _m(_SWAP, "swap-u-rows", _CHAIN,
       '(u1, u[0], "eq26"), (u2, u[1], "eq26")',
       '(u1, u[1], "eq26"), (u2, u[0], "eq26")',
       "the two motor voltages of (26) go to the wrong wheels"),
    _m(_SWAP, "swap-x2fdot-rows", _CHAIN,
       '(sg.x2fdot1, x2fdot[0], "eq16"), (sg.x2fdot2, x2fdot[1], "eq16")',
       '(sg.x2fdot1, x2fdot[1], "eq16"), (sg.x2fdot2, x2fdot[0], "eq16")',
       "the two filter rates of (16) are stored in each other's state"),
    _m(_SWAP, "swap-ahat12-laws", _CHAIN,
       '(sg.ahat1dot, laws[0], "eq15"), (sg.ahat2dot, laws[1], "eq15")',
       '(sg.ahat1dot, laws[1], "eq15"), (sg.ahat2dot, laws[0], "eq15")',
       "the two laws of (15) update each other's estimate"),
    _m(_SWAP, "swap-S3-entries", "symbolic/error_surfaces.py",
       "return sp.Matrix([x31 - x3f1, x32 - x3f2])",
       "return sp.Matrix([x32 - x3f2, x31 - x3f1])",
       "eq24_S3 returns its components in the wrong order"),
    _m(_SWAP, "swap-plant-blocks", "symbolic/plant.py",
       "sp.Matrix.vstack(eq6_kinematics(), eq7_dynamics(**inertia), eq8_actuator())",
       "sp.Matrix.vstack(eq6_kinematics(), eq8_actuator(), eq7_dynamics(**inertia))",
       "the plant stacks the motor currents' rates (8) where the wheel velocities' (7) belong"),
    # --- sign of an error surface --------------------------------------------------------
    _m(_SIGN, "S22-sign", "symbolic/error_surfaces.py",
       "return sp.Matrix([x21 - x2f1, x22 - x2f2])",
       "return sp.Matrix([x21 - x2f1, x2f2 - x22])",
       "eq17_S2 returns x2f − x2 for the second wheel"),
    _m(_SIGN, "S3-sign", "symbolic/error_surfaces.py",
       "return sp.Matrix([x31 - x3f1, x32 - x3f2])",
       "return sp.Matrix([x3f1 - x31, x3f2 - x32])",
       "eq24_S3 returns x3f − x3"),
    _m(_SIGN, "S12-row-sign", _CHAIN,
       '(sg.S12, S1[1], "eq10")',
       '(sg.S12, -S1[1], "eq10")',
       "the chain's S12 row of (10) is negated"),
    _m(_SIGN, "S31-row-sign", _CHAIN,
       '(sg.S31, S3[0], "eq24")',
       '(sg.S31, -S3[0], "eq24")',
       "the chain's S31 row of (24) is negated"),
    _m(_SIGN, "Sb13-sign", "symbolic/error_surfaces.py",
       "sp.Matrix([x_r - x11, y_r - x12, theta_r - x13])",
       "sp.Matrix([x_r - x11, y_r - x12, x13 - theta_r])",
       "eq10 defines S̄13 as x13 − θ_r"),
    _m(_SIGN, "S13-atan-sign", "symbolic/error_surfaces.py",
       "return Sb13 + sp.atan(k1 * S12 * v_r)",
       "return Sb13 - sp.atan(k1 * S12 * v_r)",
       "eq12 subtracts the arctangent"),
    # --- wrong chain wiring --------------------------------------------------------------
    _m(_WIRE, "x2fdot2-from-xbar21", "symbolic/filters.py",
       "(xbar22 - x2f2) / tau2",
       "(xbar21 - x2f2) / tau2",
       "the second filter of (16) is fed by x̄21"),
    _m(_WIRE, "S31-from-S3-2", _CHAIN,
       '(sg.S31, S3[0], "eq24")',
       '(sg.S31, S3[1], "eq24")',
       "S31 is defined from the second component of (24)"),
    _m(_WIRE, "xbar2-both-h1-plus-h2", "symbolic/virtual_control.py",
       "return sp.Matrix([h1 + h2, h1 - h2])",
       "return sp.Matrix([h1 + h2, h1 + h2])",
       "eq14_xbar2 uses h1 + h2 in both rows"),
    _m(_WIRE, "x3fdot1-reads-x3f2", "symbolic/filters.py",
       "(xbar31 - x3f1) / tau3",
       "(xbar31 - x3f2) / tau3",
       "the first filter of (23) subtracts the second filter's state"),
    _m(_WIRE, "h2-alpha2-for-alpha1", "symbolic/virtual_control.py",
       "ahat2 * (omega_r + alpha1)",
       "ahat2 * (omega_r + alpha2)",
       "h2 of (14) reads α2 where α1 belongs"),
    _m(_WIRE, "ahat3-fed-by-S3", "symbolic/adaptation.py",
       "    S2 = sp.Matrix([S21, S22])\n    Phi1 = eq19_Phi1()\n    quad",
       "    S2 = sp.Matrix([S31, S32])\n    Phi1 = eq19_Phi1()\n    quad",
       "the â3 law (22) is driven by S3 instead of S2"),
    # --- sign of an alternative law's terms ----------------------------------------------
    _m(_ALT, "emod-nu3-sign", "symbolic/adaptation.py",
       "zip((nu1, nu2, nu3, nu4), gam, (e1, e1, e2, e3), ahat)",
       "zip((nu1, nu2, -nu3, nu4), gam, (e1, e1, e2, e3), ahat)",
       "e-modification's leakage of the â3 law has the wrong sign"),
    _m(_ALT, "emod-leakage-added", "symbolic/adaptation.py",
       'tuple(u - lk for u, lk in zip(update, remark6_leakage("e-mod")))',
       'tuple(u + lk for u, lk in zip(update, remark6_leakage("e-mod")))',
       "e-modification's leakage is added to every law instead of subtracted"),
    _m(_ALT, "projection-upper-reversed", "symbolic/adaptation.py",
       "sp.And(a >= amax, u > 0)",
       "sp.And(a >= amax, u < 0)",
       "projection stops the update at â_max when it points inwards"),
    _m(_ALT, "projection-lower-reversed", "symbolic/adaptation.py",
       "sp.And(a <= 0, u < 0)",
       "sp.And(a <= 0, u > 0)",
       "projection stops the update at 0 when it points inwards"),
    _m(_ALT, "emod-ahat4-norm-of-S2", "symbolic/adaptation.py",
       "zip((nu1, nu2, nu3, nu4), gam, (e1, e1, e2, e3), ahat)",
       "zip((nu1, nu2, nu3, nu4), gam, (e1, e1, e2, e2), ahat)",
       "e-modification of â4 uses ‖S2‖ instead of ‖S3‖"),
)


class StaleMutationError(LookupError):
    """A mutation's old text does not occur exactly once in its file: the catalogue is stale."""


class CopyImportError(RuntimeError):
    """The subprocess did not import dsclab from the mutated copy."""


def _package_dirs(root: Path) -> dict[str, str]:
    """``pyproject.toml``'s ``[tool.setuptools.package-dir]``: package → folder."""
    data = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))
    return dict(data["tool"]["setuptools"]["package-dir"])


def copy_package(dest: Path, *, source: Path = REPO_ROOT) -> Path:
    """Lay the sources of ``source`` out under ``dest`` as an importable ``dsclab`` package.

    The layout follows ``pyproject.toml``'s ``package-dir`` mapping: the
    top-level package's folder contributes its ``*.py`` files, every other
    mapped folder is copied whole (sub-packages and package data included,
    byte-code caches left out).  Returns the folder to put on ``PYTHONPATH``
    (``dest``).

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     root = copy_package(Path(d))
    ...     sorted(p.name for p in (root / "dsclab").iterdir())[:2]
    ['__init__.py', 'design']
    """
    dest = Path(dest)
    pkg = dest / "dsclab"
    pkg.mkdir(parents=True, exist_ok=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.pyo")
    for name, folder in _package_dirs(source).items():
        parts = name.split(".")
        if parts[0] != "dsclab":
            raise ValueError(f"package-dir: unexpected package {name!r}")
        target = dest.joinpath(*parts)
        src = source / folder
        if len(parts) == 1:
            for py in sorted(src.glob("*.py")):
                shutil.copy2(py, target / py.name)
        else:
            shutil.copytree(src, target, ignore=ignore, dirs_exist_ok=True)
    return dest


def apply_mutation(mutation: Mutation, root: Path) -> Path:
    """Apply ``mutation`` to the copy laid out at ``root`` by :func:`copy_package`.

    ``mutation.file`` is a path of the source tree (``symbolic/controller.py``);
    it is mapped to the copy through the package-dir mapping.  Returns the
    mutated file.

    Raises
    ------
    StaleMutationError
        When the old text occurs zero or several times in the file.
    """
    target = _copy_path(mutation.file, Path(root))
    text = target.read_text(encoding="utf-8")
    count = text.count(mutation.old)
    if count != 1:
        raise StaleMutationError(
            f"mutation {mutation.name!r}: its old text occurs {count} times in "
            f"{mutation.file} (expected exactly once); the catalogue is stale, update it: "
            f"{mutation.old!r}")
    target.write_text(text.replace(mutation.old, mutation.new), encoding="utf-8")
    return target


def _copy_path(file: str, root: Path, *, source: Path = REPO_ROOT) -> Path:
    first, _, rest = file.partition("/")
    for name, folder in _package_dirs(source).items():
        if folder == first and name != "dsclab":
            return root.joinpath(*name.split("."), rest)
    return root / "dsclab" / file


def caught_by(report: dict | None) -> tuple[str, ...]:
    """The ids of the checks in a ``dsclab check --format json`` report that caught a mistake.

    A check catches a mistake when its verdict differs from its expected one
    or it lists differences from its expected result.

    Examples
    --------
    >>> caught_by({"checks": [{"id": "eq11", "verdict": "refuted", "expected": "holds"},
    ...                       {"id": "eq13", "verdict": "holds", "expected": "holds"},
    ...                       {"id": "eq30", "verdict": "holds", "expected": "holds",
    ...                        "differences": ["condition"]}]})
    ('eq11', 'eq30')
    """
    if not report:
        return ()
    return tuple(c["id"] for c in report.get("checks", ())
                 if c.get("verdict") != c.get("expected") or c.get("differences"))


@dataclass(frozen=True)
class CheckRun:
    """One ``dsclab check`` subprocess on one copy.

    ``report`` is the parsed JSON (``None`` when stdout was not JSON), ``origin``
    the files the subprocess imported ``dsclab`` and its controller from.
    """

    exit_status: int
    report: dict | None
    stderr: str
    origin: tuple[str, ...]
    seconds: float

    @property
    def caught(self) -> tuple[str, ...]:
        """Ids of the checks whose result differs from the expected one."""
        return caught_by(self.report)

    @property
    def records_without_check(self) -> tuple[str, ...]:
        """Expected-file records that no registered check answered (they also fail the run)."""
        return tuple((self.report or {}).get("records_without_check") or ())

    def verdicts(self) -> dict[str, tuple[str, str]]:
        """Check id → (verdict, expected) for the checks that caught something."""
        checks = (self.report or {}).get("checks", ())
        return {c["id"]: (c.get("verdict"), c.get("expected")) for c in checks
                if c["id"] in self.caught}

    def differences(self) -> dict[str, list]:
        """Check id → its differences from the expected result, for the checks that caught something."""
        checks = (self.report or {}).get("checks", ())
        return {c["id"]: list(c.get("differences") or ()) for c in checks
                if c["id"] in self.caught}


@dataclass(frozen=True)
class Outcome:
    """A mutation (``None`` for the unmutated control) and the run of ``dsclab check`` on it."""

    mutation: Mutation | None
    run: CheckRun | None
    error: str | None = None     # a stale mutation, an import from the wrong place, a timeout

    @property
    def name(self) -> str:
        return "control (no mutation)" if self.mutation is None else self.mutation.name

    @property
    def exit_status(self) -> int | None:
        return None if self.run is None else self.run.exit_status

    @property
    def caught(self) -> tuple[str, ...]:
        return () if self.run is None else self.run.caught

    @property
    def is_caught(self) -> bool:
        """``dsclab check`` exited 1 and named at least one check."""
        return self.error is None and self.exit_status == 1 and bool(self.caught)


_PROBE = ("import dsclab, dsclab.symbolic.controller as c; "
          "print(dsclab.__file__); print(c.__file__)")


def _env(root: Path, cache_dir: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(root), *filter(None, [env.get("PYTHONPATH")])])
    env["DSCLAB_CACHE_DIR"] = str(cache_dir)
    env["DSCLAB_TRACEBACK"] = "1"      # an internal error (exit 3) shows where it happened
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    env["PYTHONHASHSEED"] = "0"
    return env


def run_check(root: Path, *, cache_dir: Path, timeout: float = CHECK_TIMEOUT,
              python: str = sys.executable) -> CheckRun:
    """Run ``python -m dsclab.verify.cli check --format json --progress off`` on the copy ``root``.

    First a probe in the same environment imports ``dsclab`` and its
    controller and prints where from; both must lie inside ``root`` (and not
    in the installed editable package).

    Raises
    ------
    CopyImportError
        When the probe imports dsclab from anywhere else.
    subprocess.TimeoutExpired
        When a subprocess runs longer than ``timeout`` seconds.
    """
    root = Path(root).resolve()
    Path(cache_dir).mkdir(parents=True, exist_ok=True)
    env = _env(root, Path(cache_dir))
    probe = subprocess.run([python, "-c", _PROBE], cwd=root, env=env, capture_output=True,
                           text=True, timeout=timeout)
    origin = tuple(probe.stdout.split())
    if probe.returncode != 0:
        last = (probe.stderr.strip().splitlines() or ["no message"])[-1]
        raise CopyImportError(f"the copy does not import (exit {probe.returncode}): {last}")
    if len(origin) != 2 or not all(Path(p).resolve().is_relative_to(root) for p in origin):
        raise CopyImportError(f"dsclab was not imported from the copy {root} but from "
                              f"{', '.join(origin) or 'nowhere'}")
    t0 = time.perf_counter()
    proc = subprocess.run([python, "-m", "dsclab.verify.cli", "check", "--format", "json",
                           "--progress", "off"], cwd=root, env=env, capture_output=True,
                          text=True, timeout=timeout)
    seconds = time.perf_counter() - t0
    try:
        report = json.loads(proc.stdout)
    except json.JSONDecodeError:
        report = None
    return CheckRun(proc.returncode, report, proc.stderr, origin, seconds)


def run_mutation(mutation: Mutation | None, workdir: Path, *, snapshot: Path | None = None,
                 timeout: float = CHECK_TIMEOUT) -> Outcome:
    """Copy the package into ``workdir``, apply ``mutation`` (none: the control) and check it.

    ``snapshot`` is a copy made earlier by :func:`copy_package` to clone
    (default: copy the sources now), so that every run of a batch sees the
    same sources.  Failures of the harness itself (a stale mutation, an import
    from the wrong place, a timeout) are returned in :attr:`Outcome.error`, not
    raised, so that one of them does not hide the outcomes of the other
    mutations.
    """
    workdir = Path(workdir)
    if snapshot is None:
        root = copy_package(workdir / "src")
    else:
        root = workdir / "src"
        shutil.copytree(Path(snapshot) / "dsclab", root / "dsclab")
    try:
        if mutation is not None:
            apply_mutation(mutation, root)
        run = run_check(root, cache_dir=workdir / "cache", timeout=timeout)
    except (StaleMutationError, CopyImportError) as exc:
        return Outcome(mutation, None, f"{type(exc).__name__}: {exc}")
    except subprocess.TimeoutExpired as exc:
        return Outcome(mutation, None, f"timeout after {exc.timeout:.0f} s")
    return Outcome(mutation, run)


def run_many(mutations: Iterable[Mutation | None], workdir: Path, *, workers: int = 2,
             timeout: float = CHECK_TIMEOUT,
             on_done: Callable[[Outcome], None] | None = None) -> list[Outcome]:
    """:func:`run_mutation` for each of ``mutations``, ``workers`` subprocesses at a time.

    Each run gets its own folder under ``workdir``; outcomes come back in the
    order of ``mutations``.  The sources are copied once, before the first
    run, and every run clones that snapshot (so sources edited meanwhile do not
    mix into the batch).  ``on_done`` is called with each outcome as its run
    ends (in the order they end).
    """
    mutations = list(mutations)
    snapshot = copy_package(Path(workdir) / "snapshot")
    with concurrent.futures.ThreadPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(run_mutation, m, Path(workdir) / f"{i:02d}-{_slug(m)}",
                               snapshot=snapshot, timeout=timeout)
                   for i, m in enumerate(mutations)]
        if on_done is not None:
            for f in concurrent.futures.as_completed(futures):
                on_done(f.result())
        return [f.result() for f in futures]


def _slug(mutation: Mutation | None) -> str:
    return "control" if mutation is None else mutation.name


def select(catalogue: Sequence[Mutation] = CATALOGUE, *, per_kind: int,
           seed: int) -> list[Mutation]:
    """``per_kind`` mutations of each class, drawn without replacement by a seeded generator.

    The draw depends only on the catalogue's order and ``seed``, so a run is
    reproducible; the selection keeps the catalogue's order.

    Examples
    --------
    >>> picked = select(per_kind=2, seed=0)
    >>> len(picked), picked == select(per_kind=2, seed=0)
    (8, True)
    >>> sorted({m.kind for m in picked}) == sorted(KINDS)
    True
    """
    rng = np.random.default_rng(seed)
    chosen: set[str] = set()
    for kind in KINDS:
        members = [m for m in catalogue if m.kind == kind]
        size = min(per_kind, len(members))
        for i in rng.choice(len(members), size=size, replace=False):
            chosen.add(members[int(i)].name)
    return [m for m in catalogue if m.name in chosen]


def markdown_table(outcomes: Sequence[Outcome]) -> str:
    """The README's table: class | mutation | file | caught by (check ids) | exit.

    Examples
    --------
    >>> m = CATALOGUE[0]
    >>> run = CheckRun(1, {"checks": [{"id": "eq30", "verdict": "refuted",
    ...                                "expected": "holds"}]}, "", (), 1.0)
    >>> print(markdown_table([Outcome(m, run)]).splitlines()[2])
    | component swap | `swap-S2-rows` | symbolic/controller.py | eq30 | 1 |
    """
    lines = ["| class | mutation | file | caught by (check ids) | exit |",
             "| --- | --- | --- | --- | --- |"]
    for o in outcomes:
        kind = "control" if o.mutation is None else o.mutation.kind
        file = "—" if o.mutation is None else o.mutation.file
        if o.error is not None:
            caught = f"harness error: {o.error.splitlines()[0][:120]}"
        elif o.caught:
            caught = ", ".join(o.caught)
        elif o.exit_status == 1 and o.run.records_without_check:
            caught = ("no check; records without check: "
                      + ", ".join(o.run.records_without_check))
        elif o.exit_status == 0:
            caught = "—" if o.mutation is None else "**not caught**"
        else:
            caught = f"no check named (exit {o.exit_status})"
        exit_status = "—" if o.exit_status is None else str(o.exit_status)
        lines.append(f"| {kind} | `{o.name}` | {file} | {caught} | {exit_status} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Script mode: run the catalogue (and the control) and print the table; exit 1 if any is missed."""
    parser = argparse.ArgumentParser(
        prog="python -m tests.symbolic.assembly_mutations",
        description="Seed each assembly mistake of the catalogue into a copy of dsclab and "
                    "run `dsclab check` on it; print which checks caught it.")
    parser.add_argument("--table", action="store_true",
                        help="print the Markdown table (the default output)")
    parser.add_argument("--only", nargs="+", metavar="NAME", default=None,
                        help="run only these mutations")
    parser.add_argument("--list", action="store_true", help="list the catalogue and exit")
    parser.add_argument("--no-control", action="store_true",
                        help="skip the unmutated control run")
    parser.add_argument("--workers", type=int, default=2, help="subprocesses at a time")
    parser.add_argument("--json", type=Path, default=None, metavar="FILE",
                        help="also write the outcomes (caught ids, verdicts, seconds) as JSON")
    args = parser.parse_args(argv)
    if args.list:
        for m in CATALOGUE:
            print(f"{m.kind:<22} {m.name:<28} {m.file:<30} {m.mistake}")
        return 0
    mutations: list[Mutation | None] = list(CATALOGUE)
    if args.only:
        known = {m.name: m for m in CATALOGUE}
        unknown = [n for n in args.only if n not in known]
        if unknown:
            parser.error(f"--only: unknown mutation(s) {', '.join(unknown)}")
        mutations = [known[n] for n in args.only]
    if not args.no_control:
        mutations.insert(0, None)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="dsclab-mutations-") as work:
        outcomes = run_many(mutations, Path(work), workers=args.workers, on_done=_progress)
    print(markdown_table(outcomes))
    missed = [o.name for o in outcomes if o.mutation is not None and not o.is_caught]
    control = [o for o in outcomes if o.mutation is None]
    bad_control = [o for o in control if o.error is not None or o.exit_status != 0]
    print(f"\n{len(outcomes)} runs in {time.perf_counter() - t0:.0f} s; "
          f"{sum(o.is_caught for o in outcomes)} mutations caught, {len(missed)} missed"
          + (f" ({', '.join(missed)})" if missed else "")
          + ("; the control run did NOT pass clean" if bad_control else ""))
    if args.json is not None:
        args.json.write_text(json.dumps([_outcome_dict(o) for o in outcomes], indent=2,
                                        ensure_ascii=False) + "\n", encoding="utf-8")
    return 1 if missed or bad_control else 0


def _progress(o: Outcome) -> None:
    seconds = "" if o.run is None else f" in {o.run.seconds:.0f} s"
    print(f"  {o.name}: exit {o.exit_status}, caught by {', '.join(o.caught) or 'nothing'}"
          f"{seconds}{'' if o.error is None else '; ' + o.error}", file=sys.stderr, flush=True)


def _outcome_dict(o: Outcome) -> dict:
    return {"name": o.name, "kind": None if o.mutation is None else o.mutation.kind,
            "file": None if o.mutation is None else o.mutation.file,
            "exit": o.exit_status, "caught_by": list(o.caught), "error": o.error,
            "verdicts": {} if o.run is None else {k: list(v) for k, v in o.run.verdicts().items()},
            "differences": {} if o.run is None else o.run.differences(),
            "records_without_check": [] if o.run is None else list(o.run.records_without_check),
            "seconds": None if o.run is None else round(o.run.seconds, 1),
            "stderr_tail": None if o.run is None else o.run.stderr[-800:]}


if __name__ == "__main__":
    sys.exit(main())
