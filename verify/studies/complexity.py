"""Remark 3, measured: how large DSC and backstepping controllers are, level by level.

Remark 3 of the paper says DSC avoids the "explosion of complexity" of
backstepping, whose virtual controls must be differentiated at every step.
:func:`complexity` measures it on the two generated chains
(:func:`~dsclab.symbolic.controller.controller_chain`,
:func:`~dsclab.symbolic.backstepping.backstepping_chain`) along the design:

level 1, kinematics
    output x̄2 (14); evaluated per call: x̄2, â̇1, â̇2;
level 2, + robot dynamics
    output x̄3 (21); per call also ẋ2f (DSC: the filter (16); backstepping:
    dx̄2/dt), â̇3;
level 3, + actuator dynamics
    output u (26); per call also ẋ3f, â̇4.

For each controller and level: the size of the output written in the
controller's inputs (SymPy ``count_ops`` of the expanded expression, and
after ``cse``), the size of everything evaluated per call after ``cse``,
CasADi ``n_instructions`` of the translated Function, lines of its generated
C, and the median time per call of that C compiled with ``-O2``.  Nothing is
typed: every number comes from the chains, so a longer chain gives larger
numbers (see the tests).

Examples
--------
>>> t = complexity(timing=False, levels=(1,))
>>> [(r.controller, r.level) for r in t.rows]
[('dsc', 1), ('backstepping', 1)]
>>> t.row('dsc', 1).output_ops == t.row('backstepping', 1).output_ops
True
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Sequence

import casadi as ca
import numpy as np
import sympy as sp

from ...design.translate import translate_chain
from ...symbolic import signals as sg
from ...symbolic.backstepping import BACKSTEPPING_INPUTS, backstepping_chain
from ...symbolic.controller import CONTROLLER_INPUTS, controller_chain
from ...symbolic.symbols import u1, u2

__all__ = ["LEVELS", "PLOT_MEASURES", "ComplexityRow", "ComplexityTable", "complexity",
           "measure_chain"]

#: The panels of :meth:`ComplexityTable.plot`: (row field, title, y label with unit).
PLOT_MEASURES = (
    ("output_ops", "(a) ops of the output (expanded)", "operations (count, log scale)"),
    ("output_ops_cse", "(b) ops of the output after cse", "operations (count, log scale)"),
    ("n_instructions", "(c) CasADi instructions per call", "instructions (count, log scale)"),
    ("ns_per_call", "(d) time per call, compiled C", "time per call (ns, log scale)"),
)

#: Level → (name, output symbols, symbols evaluated per call besides the output).
LEVELS = {
    1: ("kinematics", (sg.xbar21, sg.xbar22), (sg.ahat1dot, sg.ahat2dot)),
    2: ("+ robot dynamics", (sg.xbar31, sg.xbar32),
        (sg.ahat1dot, sg.ahat2dot, sg.ahat3dot, sg.x2fdot1, sg.x2fdot2)),
    3: ("+ actuator dynamics", (u1, u2),
        (sg.ahat1dot, sg.ahat2dot, sg.ahat3dot, sg.ahat4dot, sg.x2fdot1, sg.x2fdot2,
         sg.x3fdot1, sg.x3fdot2)),
}
_OUTPUT_NAME = {1: "x̄2", 2: "x̄3", 3: "u"}


@dataclass(frozen=True)
class ComplexityRow:
    """Sizes of one controller at one level of the design (see module docstring)."""

    controller: str
    level: int
    level_name: str
    output: str
    definitions: int
    output_ops: int
    output_ops_cse: int
    per_call_ops_cse: int
    n_instructions: int
    c_lines: int
    ns_per_call: float | None


@dataclass(frozen=True)
class ComplexityTable:
    """All rows of :func:`complexity`."""

    rows: tuple[ComplexityRow, ...]

    def row(self, controller: str, level: int) -> ComplexityRow:
        """The row of ``controller`` at ``level``."""
        for r in self.rows:
            if r.controller == controller and r.level == level:
                return r
        raise KeyError((controller, level))

    def to_dict(self) -> dict:
        """JSON-ready rows."""
        return {"rows": [asdict(r) for r in self.rows]}

    def to_text(self) -> str:
        """A table with the backstepping/DSC ratio of each measure at the last level."""
        head = (f"{'controller':13s} {'level':22s} {'output':6s} {'defs':>5s} {'ops':>9s} "
                f"{'ops(cse)':>9s} {'call(cse)':>10s} {'casadi':>7s} {'C lines':>8s} "
                f"{'ns/call':>8s}")
        lines = ["Remark 3 measured: size of the controller along the design chain",
                 "(ops: count_ops of the output written in the inputs; cse: after common-"
                 "subexpression elimination; call: everything evaluated per call; casadi: "
                 "n_instructions; ns/call: compiled C, -O2)", head, "-" * len(head)]
        for r in self.rows:
            ns = f"{r.ns_per_call:8.1f}" if r.ns_per_call is not None else f"{'-':>8s}"
            lines.append(f"{r.controller:13s} {f'{r.level} {r.level_name}':22s} {r.output:6s} "
                         f"{r.definitions:5d} {r.output_ops:9d} {r.output_ops_cse:9d} "
                         f"{r.per_call_ops_cse:10d} {r.n_instructions:7d} {r.c_lines:8d} {ns}")
        levels = sorted({r.level for r in self.rows})
        for lv in levels:
            try:
                d, b = self.row("dsc", lv), self.row("backstepping", lv)
            except KeyError:
                continue
            parts = [f"ops x{b.output_ops / d.output_ops:.1f}",
                     f"ops(cse) x{b.output_ops_cse / d.output_ops_cse:.1f}",
                     f"casadi x{b.n_instructions / d.n_instructions:.1f}",
                     f"C lines x{b.c_lines / d.c_lines:.1f}"]
            if d.ns_per_call and b.ns_per_call:
                parts.append(f"time x{b.ns_per_call / d.ns_per_call:.1f}")
            lines.append(f"backstepping / DSC at level {lv}: " + ", ".join(parts))
        return "\n".join(lines)

    def plot(self, path: str | Path | None = None):
        """Four panels (expanded ops, ops after cse, CasADi instructions, ns per call) vs level."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        fig = Figure(figsize=(10, 7), layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(2, 2).ravel()
        for ax, (key, title, ylabel) in zip(axes, PLOT_MEASURES):
            drawn = False
            for ctrl, style in (("dsc", dict(color="C0", marker="o", ls="-")),
                                ("backstepping", dict(color="C2", marker="s", ls="-."))):
                rows = [r for r in self.rows if r.controller == ctrl]
                ys = [getattr(r, key) for r in rows]
                if any(y is None for y in ys):
                    continue
                ax.plot([r.level for r in rows], ys, label=ctrl, **style)
                drawn = True
            ax.set_title(title, loc="left", fontsize=10)
            ax.set_ylabel(ylabel)
            ax.set_xticks([1, 2, 3], ["kinematics", "+ dynamics", "+ actuator"])
            ax.set_xlabel("design level (Remark 3)")
            if not drawn:
                ax.text(0.5, 0.5, "not measured (run with timing)", ha="center",
                        transform=ax.transAxes)
                continue
            ax.set_yscale("log")
            ax.margins(x=0.12)   # room for the tick labels at the ends
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=8)
        fig.suptitle("Remark 3: DSC vs backstepping along the design chain")
        if path is not None:
            fig.savefig(path, dpi=130)
        return fig

    def write(self, out: str | Path) -> dict:
        """``complexity.txt``, ``complexity.json``, ``complexity.png`` in ``out``."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        files = {"complexity.txt": out / "complexity.txt",
                 "complexity.json": out / "complexity.json",
                 "complexity.png": out / "complexity.png"}
        files["complexity.txt"].write_text(self.to_text() + "\n", encoding="utf-8")
        files["complexity.json"].write_text(json.dumps(self.to_dict(), indent=2) + "\n",
                                            encoding="utf-8")
        self.plot(files["complexity.png"])
        return files


def _prune(chain, targets) -> list:
    """The definitions ``targets`` depend on, in chain order."""
    defs = {d.symbol: d for d in chain}
    need: set = set()
    stack = list(targets)
    while stack:
        s = stack.pop()
        if s in need or s not in defs:
            continue
        need.add(s)
        stack.extend(defs[s].expr.free_symbols)
    return [d for d in chain if d.symbol in need]


def _expanded(chain, targets) -> list:
    defs = {d.symbol: d.expr for d in chain}
    memo: dict = {}

    def ex(s):
        if s not in defs:
            return s
        if s not in memo:
            e = defs[s]
            memo[s] = e.xreplace({a: ex(a) for a in e.free_symbols if a in defs})
        return memo[s]
    return [ex(t) for t in targets]


def _ops_cse(exprs) -> int:
    repl, reduced = sp.cse(exprs)
    return int(sum(sp.count_ops(e) for _, e in repl) + sum(sp.count_ops(e) for e in reduced))


def _c_lines(fn: ca.Function) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False})
        gen.add(fn)
        gen.generate(tmp + os.sep)
        return Path(tmp, f"{fn.name()}.c").read_text().count("\n")


def _sample_inputs(spec) -> list:
    """A fixed, typical operating point (the paper's initial condition), per input vector."""
    from ...design.initial import initial_state
    from ...design.scenario import Scenario
    s = Scenario.paper()
    X0 = initial_state(s)
    values = {"x1": X0[0:3], "x2": X0[3:5] + 0.1, "x3": X0[5:7] + 0.1,
              "ref": np.r_[X0[7:10], s.reference.evaluate(1.0)], "xc": X0[10:18] + 0.01,
              "gains": s.gains.vector(), "ref_hi": np.full(4, 0.01),
              "phys": s.physical.vector()}
    return [values[name] for name in spec]


def measure_chain(chain: Sequence, level: int, *, controller: str, spec: dict,
                  timing: bool = True, calls: int = 100_000) -> ComplexityRow:
    """Measure one chain at one level (see module docstring); ``spec`` names its inputs."""
    name, outputs, extra = LEVELS[level]
    targets = (*outputs, *extra)
    pruned = _prune(chain, targets)
    fn = _level_function(chain, level, controller=controller, spec=spec)
    out_exprs = _expanded(pruned, outputs)
    ns = None
    if timing:
        from ..sim.cbuild import CompilerMissing, ns_per_call
        try:
            ns = ns_per_call(fn, _sample_inputs(spec), calls=calls)
        except CompilerMissing:
            ns = None
    return ComplexityRow(
        controller=controller, level=level, level_name=name, output=_OUTPUT_NAME[level],
        definitions=len(pruned), output_ops=int(sum(sp.count_ops(e) for e in out_exprs)),
        output_ops_cse=_ops_cse(out_exprs),
        per_call_ops_cse=_ops_cse(_expanded(pruned, targets)),
        n_instructions=fn.n_instructions(), c_lines=_c_lines(fn), ns_per_call=ns)


#: Fields of a :class:`ComplexityRow` that depend only on the symbolic source (cached).
_SIZE_FIELDS = ("definitions", "output_ops", "output_ops_cse", "per_call_ops_cse",
                "n_instructions", "c_lines")


def _cached_sizes(key: str) -> dict:
    """(controller, level) → the size fields cached under ``key`` ({} when none)."""
    from .result_cache import CacheRejected, read_cached

    def validate(payload):
        out = {}
        for rec in payload["rows"]:
            ctrl, lv = rec["controller"], rec["level"]
            if ctrl not in ("dsc", "backstepping") or lv not in LEVELS:
                raise CacheRejected(f"a row for {ctrl!r} at level {lv!r}")
            sizes = {f: rec[f] for f in _SIZE_FIELDS}
            if not all(type(v) is int and v >= 0 for v in sizes.values()):
                raise CacheRejected(f"a size of {ctrl} at level {lv} is not a count")
            out[(ctrl, lv)] = sizes
        return out
    return read_cached("complexity", key, validate=validate) or {}


def complexity(*, levels: Sequence[int] = (1, 2, 3), timing: bool = True,
               calls: int = 100_000, cache: bool = True) -> ComplexityTable:
    """Measure DSC and backstepping at each of ``levels`` (:class:`ComplexityTable`).

    Parameters
    ----------
    levels
        Subset of 1, 2, 3 (:data:`LEVELS`).
    timing
        Also time each level's Function in compiled C (needs a C compiler;
        ``None`` without one).
    calls
        Calls per timing repetition.
    cache
        Reuse the sizes (every field but ``ns_per_call``, which is measured each
        time) computed by an earlier run with the same symbolic source and
        library versions (:mod:`~dsclab.verify.studies.result_cache`, kind
        ``complexity``); False: compute them again.
    """
    for lv in levels:
        if lv not in LEVELS:
            raise ValueError(f"levels: expected values in 1, 2, 3, got {lv!r}")
    from .result_cache import source_fingerprint, write_cached
    key = source_fingerprint(extra=[b"complexity"]) if cache else None
    known = _cached_sizes(key) if key is not None else {}
    if known and all((c, lv) in known for lv in levels for c in ("dsc", "backstepping")) \
            and not timing:
        return ComplexityTable(tuple(_row_from_sizes(c, lv, known[(c, lv)], None)
                                     for lv in levels for c in ("dsc", "backstepping")))
    chains = {"dsc": (controller_chain(), dict(CONTROLLER_INPUTS)),
              "backstepping": (backstepping_chain(),
                               {**CONTROLLER_INPUTS, **BACKSTEPPING_INPUTS})}
    rows = []
    for lv in levels:
        for ctrl, (chain, spec) in chains.items():
            if (ctrl, lv) in known:
                ns = _time_level(chain, lv, controller=ctrl, spec=spec, calls=calls)
                rows.append(_row_from_sizes(ctrl, lv, known[(ctrl, lv)], ns))
            else:
                rows.append(measure_chain(chain, lv, controller=ctrl, spec=spec,
                                          timing=timing, calls=calls))
    if key is not None and any((r.controller, r.level) not in known for r in rows):
        merged = {**known, **{(r.controller, r.level): {f: getattr(r, f) for f in _SIZE_FIELDS}
                              for r in rows}}
        write_cached("complexity", key, {"rows": [
            {"controller": c, "level": lv, **sizes} for (c, lv), sizes in merged.items()]})
    return ComplexityTable(tuple(rows))


def _row_from_sizes(controller: str, level: int, sizes: dict, ns: float | None) -> ComplexityRow:
    name, _, _ = LEVELS[level]
    return ComplexityRow(controller=controller, level=level, level_name=name,
                         output=_OUTPUT_NAME[level], ns_per_call=ns, **sizes)


def _level_function(chain: Sequence, level: int, *, controller: str, spec: dict) -> ca.Function:
    """The CasADi Function of one level: (output, per-call values) of the pruned chain."""
    _, outputs, extra = LEVELS[level]
    pruned = _prune(chain, (*outputs, *extra))
    vectors = []
    env = {}
    for vec, syms in spec.items():
        v = ca.SX.sym(vec, len(syms))
        vectors.append(v)
        env.update({s: v[i] for i, s in enumerate(syms)})
    values = translate_chain(pruned, env)
    return ca.Function(f"{controller}_level{level}", vectors,
                       [ca.vertcat(*[values[t] for t in outputs]),
                        ca.vertcat(*[values[t] for t in extra])],
                       list(spec), ["output", "per_call"], {"cse": True})


def _time_level(chain: Sequence, level: int, *, controller: str, spec: dict,
                calls: int) -> float | None:
    """ns per call of the level's Function compiled in C (None without a compiler)."""
    from ..sim.cbuild import CompilerMissing, ns_per_call
    fn = _level_function(chain, level, controller=controller, spec=spec)
    try:
        return ns_per_call(fn, _sample_inputs(spec), calls=calls)
    except CompilerMissing:
        return None
