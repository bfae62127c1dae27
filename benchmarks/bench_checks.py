"""Benchmark of ``dsclab check``: time per check, the total, and the staged simplifier
against plain ``sympy.simplify``.

Run from a clean clone::

    pip install -e .
    python benchmarks/bench_checks.py            # 3 fresh processes + the simplifier comparison
    python benchmarks/bench_checks.py --runs 5 --json bench_checks.json

1. **Full registry, cold.** ``dsclab check --format json`` is run in ``--runs`` fresh
   Python processes (nothing cached: every SymPy derivation is redone). The script
   prints the median wall time of the whole command, the median time of each check
   (from the JSON), the time spent comparing the results with the reviewed expected
   file (``symbolic/expected.toml``: symbolic equivalence of conditions and corrected
   forms, counterexamples re-evaluated), and the ratio to the 60 s target on a 2-core
   machine.
2. **Staged simplifier vs ``sympy.simplify``.** Identity checks prove ``lhs − rhs = 0``
   with :func:`dsclab.symbolic.checking.is_zero`, which tries ``expand``, ``cancel``,
   ``expand_trig`` and ``trigsimp`` before ``simplify``. The alternative a SymPy user
   would write is ``simplify(lhs - rhs) == 0``. Both run here in the same process on
   the same checks (eq7, eq11, eq13, eq36, eq38, eq25), median of ``--reps`` calls each.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

TARGET_S = 60.0


def cold_runs(n: int) -> tuple[list[float], dict[str, list[float]], list[float]]:
    totals, per, comparing = [], {}, []
    for _ in range(n):
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-m", "dsclab.verify.cli", "check", "--format", "json",
                              "--progress", "off"], capture_output=True, text=True, check=False)
        totals.append(time.perf_counter() - t0)
        if out.returncode not in (0, 1):
            sys.exit(f"dsclab check failed: {out.stderr}")
        data = json.loads(out.stdout)
        comparing.append(float(data.get("compare_seconds", 0.0)))
        for c in data["checks"]:
            per.setdefault(c["id"], []).append(c["seconds"])
    return totals, per, comparing


def simplifier_comparison(reps: int) -> list[tuple[str, float, float]]:
    import sympy as sp

    from dsclab.symbolic import checking
    from dsclab.verify.studies.checks import registry

    reg = registry()
    staged = checking.is_zero
    plain = lambda e: sp.simplify(e) == 0            # noqa: E731 - the alternative, verbatim
    rows = []
    for cid in ("eq7", "eq11", "eq13", "eq25", "eq36", "eq38"):
        times = {}
        for name, fn in (("staged", staged), ("simplify", plain)):
            checking.is_zero = fn
            samples = []
            for _ in range(reps):
                t0 = time.perf_counter()
                verdict = reg[cid].func().verdict.value
                samples.append(time.perf_counter() - t0)
            assert verdict == "holds", (cid, name, verdict)
            times[name] = statistics.median(samples)
        checking.is_zero = staged
        rows.append((cid, times["staged"], times["simplify"]))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="fresh processes for the cold run")
    ap.add_argument("--reps", type=int, default=3, help="repetitions per simplifier timing")
    ap.add_argument("--json", default=None, help="also write the figures to this JSON file")
    args = ap.parse_args()

    totals, per, comparing = cold_runs(args.runs)
    total = statistics.median(totals)
    print(f"dsclab check, {len(per)} checks, {args.runs} fresh processes")
    print(f"{'check':<18} {'median s':>9}")
    for cid, ts in sorted(per.items(), key=lambda kv: -statistics.median(kv[1])):
        print(f"{cid:<18} {statistics.median(ts):9.3f}")
    inside = sum(statistics.median(ts) for ts in per.values())
    print(f"\ntotal wall time (median, incl. interpreter start and imports): {total:.2f} s; "
          f"sum of check times {inside:.2f} s")
    print(f"comparison with the expected file (all checks, median): "
          f"{statistics.median(comparing):.2f} s")
    print(f"target {TARGET_S:.0f} s on a 2-core machine: {total / TARGET_S:.2f} of the budget "
          f"({'met' if total < TARGET_S else 'NOT met'})")

    rows = simplifier_comparison(args.reps)
    print("\nstaged is_zero vs simplify(lhs - rhs) == 0, same process, median of "
          f"{args.reps} (warm SymPy cache after the first call)")
    print(f"{'check':<8} {'staged s':>9} {'simplify s':>11} {'ratio':>7}")
    for cid, a, b in rows:
        print(f"{cid:<8} {a:9.3f} {b:11.3f} {b / a:7.1f}x")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"total_median_s": total, "totals_s": totals,
                       "compare_median_s": statistics.median(comparing),
                       "per_check_median_s": {k: statistics.median(v) for k, v in per.items()},
                       "simplifier": [{"check": c, "staged_s": a, "simplify_s": b}
                                      for c, a, b in rows]}, fh, indent=2)


if __name__ == "__main__":
    main()
