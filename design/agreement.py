"""Checks that the CasADi Functions are the SymPy chain, and that the filters start as (16), (23) say.

``translation``
    :func:`~dsclab.design.functions.controller_function` and
    :func:`~dsclab.design.functions.closed_loop_function`, for every adaptation
    kind, against the SymPy chain fully assembled by
    :func:`dsclab.symbolic.closed_loop.assemble` and evaluated with mpmath at
    30 significant digits, at seeded random points.
``eq16-initial``, ``eq23-initial``
    the initial controller state of the simulator
    (:func:`~dsclab.design.functions.initial_state_function`, used by
    :mod:`dsclab.design.initial`) gives y2(0) = x2f(0) − x̄2(0) = 0 and
    y3(0) = x3f(0) − x̄3(0) = 0 of (28), (29).

Examples
--------
>>> check_eq16_initial().verdict.value
'holds'
"""

from __future__ import annotations

from functools import lru_cache
from typing import Mapping, Sequence

import casadi as ca
import mpmath
import numpy as np
import sympy as sp

from ..symbolic import signals as sg
from ..symbolic.adaptation import ADAPTATION_KINDS
from ..symbolic.checking import Finding, Verdict, check
from ..symbolic.closed_loop import assemble, closed_loop_rates
from ..symbolic.controller import CONTROLLER_INPUTS, DIAGNOSTICS, U_OUT, XC_DOT
from ..symbolic.symbols import ADAPTATION, GAINS, PHYSICAL, TAU_D, X1, X2, X3, XC, XR, ZR
from .functions import closed_loop_function, controller_function, initial_state_function
from .scenario import ControllerOptions, Scenario

__all__ = ["check_translation", "check_eq16_initial", "check_eq23_initial", "CHECK_OPTIONS",
           "RTOL", "DIGITS", "sample_controller_inputs"]

#: Relative tolerance (and, scaled by max(1, the block's largest |value|), absolute tolerance).
RTOL = 1e-12
#: Significant digits of the mpmath reference evaluation of the SymPy chain.
DIGITS = 30
#: The options the translation is checked with, per adaptation kind: ν and â_max chosen so that
#: the e-modification leakage is visible and projection points fall on both sides of its bounds.
CHECK_OPTIONS = {
    "sigma": ControllerOptions(),
    "e-mod": ControllerOptions(adaptation="e-mod", nu=(0.05, 0.02, 0.03, 0.04)),
    "projection": ControllerOptions(adaptation="projection", ahat_max=(2.0, 1.5, 1.0, 0.5)),
}
_OUTPUT_SYMBOLS = {"u": U_OUT, "xc_dot": XC_DOT, **DIAGNOSTICS}
#: Blocks sharing one absolute-tolerance scale (each adaptation law on its own: their sizes differ
#: by orders of magnitude).
_CONTROLLER_BLOCKS = (("u", 2), ("x2f_dot", 2), ("x3f_dot", 2), ("ahat1_dot", 1), ("ahat2_dot", 1),
                      ("ahat3_dot", 1), ("ahat4_dot", 1), ("S1", 3), ("S13", 1), ("S2", 2),
                      ("S3", 2), ("xbar2", 2), ("xbar3", 2))
_CLOSED_LOOP_BLOCKS = (("x1_dot", 3), ("x2_dot", 2), ("x3_dot", 2), ("xr_dot", 3), ("x2f_dot", 2),
                       ("x3f_dot", 2), ("ahat1_dot", 1), ("ahat2_dot", 1), ("ahat3_dot", 1),
                       ("ahat4_dot", 1), *_CONTROLLER_BLOCKS[:1], *_CONTROLLER_BLOCKS[7:],
                       ("zr", 3))
_RANGES = {"x1": ((-3, 3), (-3, 3), (-np.pi, np.pi)), "x2": ((-5, 5),) * 2, "x3": ((-3, 3),) * 2,
           "xr": ((-3, 3), (-3, 3), (-np.pi, np.pi)), "zr": ((0.05, 1.0), (-0.5, 0.5), (-0.5, 0.5)),
           "x2f": ((-5, 5),) * 2, "x3f": ((-3, 3),) * 2}


def _gains(rng: np.random.Generator) -> np.ndarray:
    """Positive gains in GAINS order: k in [0.5, 5], γ in [0.1, 5], σ in [1e-3, 0.1], τ in [0.01, 0.1], δ in [0.5, 2]."""
    lo = [0.5] * 5 + [0.1] * 4 + [1e-3] * 4 + [0.01] * 2 + [0.5] * 2
    hi = [5.0] * 5 + [5.0] * 4 + [0.1] * 4 + [0.1] * 2 + [2.0] * 2
    return rng.uniform(lo, hi)


def sample_controller_inputs(rng: np.random.Generator, options: ControllerOptions
                             ) -> dict[str, np.ndarray]:
    """Realistic controller inputs by name (x1, x2, x3, ref, xc, gains).

    Positions in [−3, 3] m, angles in [−π, π], wheel velocities and x2f in [−5, 5] rad/s,
    currents and x3f in [−3, 3] A, v_r in [0.05, 1] m/s, ω_r, v̇_r in [−0.5, 0.5], positive
    gains, and â_j in [−0.3, 1.3]·â_max,j of ``options`` (both sides of the projection bounds).

    Examples
    --------
    >>> p = sample_controller_inputs(np.random.default_rng(0), ControllerOptions())
    >>> [len(p[k]) for k in ('x1', 'ref', 'xc', 'gains')]
    [3, 6, 8, 17]
    """
    def draw(key):
        return np.array([rng.uniform(lo, hi) for lo, hi in _RANGES[key]])
    amax = np.array(options.ahat_max if options.adaptation == "projection" else (3.0,) * 4)
    ahat = rng.uniform(-0.3, 1.3, 4) * amax
    return {"x1": draw("x1"), "x2": draw("x2"), "x3": draw("x3"),
            "ref": np.concatenate([draw("xr"), draw("zr")]),
            "xc": np.concatenate([draw("x2f"), draw("x3f"), ahat]), "gains": _gains(rng)}


def _constants(options: ControllerOptions) -> dict:
    return dict(zip(ADAPTATION, [sp.Float(v, DIGITS) for v in (*options.nu, *options.ahat_max)]))


class _MpEvaluator:
    """``exprs`` lambdified to mpmath and evaluated at :data:`DIGITS` significant digits."""

    def __init__(self, args: Sequence[sp.Symbol], exprs: Sequence[sp.Expr]):
        self.f = sp.lambdify(list(args), list(exprs), modules="mpmath", cse=True)

    def __call__(self, values: Sequence[float]) -> np.ndarray:
        with mpmath.workdps(DIGITS):
            out = self.f(*[mpmath.mpf(float(v)) for v in values])
            return np.array([float(v) for v in out])


@lru_cache(maxsize=4)
def _controller_reference(kind: str, consts: tuple) -> _MpEvaluator:
    args = [s for group in CONTROLLER_INPUTS.values() for s in group]
    subs = dict(consts)
    exprs = [assemble(s, adaptation=kind).xreplace(subs) for group in _OUTPUT_SYMBOLS.values()
             for s in group]
    return _MpEvaluator(args, exprs)


_CL_ARGS = (*X1, *X2, *X3, *XR, *XC, *PHYSICAL, *GAINS, *TAU_D, *ZR)


@lru_cache(maxsize=4)
def _closed_loop_reference(kind: str, consts: tuple) -> _MpEvaluator:
    rates = closed_loop_rates(kind)
    subs = dict(consts)
    xdot = [assemble(rates[x], adaptation=kind).xreplace(subs) for x in (*X1, *X2, *X3, *XR, *XC)]
    diag = [s for group in DIAGNOSTICS.values() for s in group]
    y = [assemble(s, adaptation=kind).xreplace(subs) for s in (*U_OUT, *diag)] + list(ZR)
    return _MpEvaluator(_CL_ARGS, xdot + y)


def _blocks(names_sizes):
    out, i = [], 0
    for name, n in names_sizes:
        out.append((name, slice(i, i + n)))
        i += n
    return out


def _worst(got: np.ndarray, ref: np.ndarray, blocks) -> tuple[float, str, int]:
    """Largest error / tolerance over the blocks: (ratio, block name, index in block)."""
    worst = (0.0, "", 0)
    for name, sl in blocks:
        g, r = got[sl], ref[sl]
        tol = RTOL * np.abs(r) + RTOL * max(1.0, float(np.max(np.abs(r))))
        with np.errstate(invalid="ignore"):
            ratio = np.where(np.isfinite(g) & np.isfinite(r), np.abs(g - r) / tol, np.inf)
        j = int(np.argmax(ratio))
        if ratio[j] > worst[0]:
            worst = (float(ratio[j]), name, j)
    return worst


@check("translation", claim="the CasADi controller and closed-loop Functions, for every adaptation "
                            "kind, equal the SymPy chain (and plant (6)-(8), reference robot (9)) "
                            "they are translated from",
       method="≥ 20 seeded random points per kind (realistic ranges, positive gains, projection "
              "on both sides of its bounds); the SymPy side fully assembled by "
              "closed_loop.assemble and evaluated with mpmath at 30 digits; every output within "
              "rtol 1e-12 and atol 1e-12·max(1, |block|)",
       order=27.8)
def check_translation(*, controllers: Mapping[str, ca.Function] | None = None,
                      closed_loops: Mapping[str, ca.Function] | None = None,
                      points: int = 20, seed: int = 0) -> Finding:
    """Differential test of the CasADi Functions against the SymPy chain.

    Parameters
    ----------
    controllers, closed_loops
        ``kind → Function`` replacing :func:`controller_function` /
        :func:`closed_loop_function` (paper schedule) for that kind, with their
        signatures (e.g. one translated from a mutated chain).
    points
        Seeded points per kind and Function.

    Examples
    --------
    >>> check_translation(points=2).verdict.value
    'holds'
    """
    controllers, closed_loops = dict(controllers or {}), dict(closed_loops or {})
    rng = np.random.default_rng(seed)
    paper = Scenario.paper()
    schedule = paper.reference
    ctrl_blocks = _blocks(_CONTROLLER_BLOCKS)
    cl_blocks = _blocks(_CLOSED_LOOP_BLOCKS)
    worst_all, n = (0.0, "", 0, "", None), 0
    for kind in ADAPTATION_KINDS:
        options = CHECK_OPTIONS[kind]
        consts = tuple(sorted(_constants(options).items(), key=lambda kv: kv[0].name))
        f = controllers.get(kind) or controller_function(options)
        ref = _controller_reference(kind, consts)
        for _ in range(points):
            inp = sample_controller_inputs(rng, options)
            got = np.concatenate([np.asarray(o, dtype=float).ravel() for o in
                                  f(*[inp[k] for k in CONTROLLER_INPUTS])])
            want = ref(np.concatenate([inp[k] for k in CONTROLLER_INPUTS]))
            ratio, block, j = _worst(got, want, ctrl_blocks)
            n += 1
            if ratio > worst_all[0]:
                worst_all = (ratio, block, j, f"controller ({kind})", inp)
        g = closed_loops.get(kind) or closed_loop_function(schedule, options)
        cref = _closed_loop_reference(kind, consts)
        phys0 = paper.physical.vector()
        for _ in range(points):
            inp = sample_controller_inputs(rng, options)
            t = float(rng.uniform(0.0, 60.0))
            X = np.concatenate([inp["x1"], inp["x2"], inp["x3"], inp["ref"][:3], inp["xc"]])
            phys = phys0 * rng.uniform(0.8, 1.2, phys0.size)
            tau_d = rng.normal(0.0, 0.7, 2)
            p = np.concatenate([phys, inp["gains"]])
            Xdot, Y = (np.asarray(o, dtype=float).ravel() for o in g(t, X, p, tau_d))
            want = cref(np.concatenate([X, phys, inp["gains"], tau_d, schedule.evaluate(t)]))
            ratio, block, j = _worst(np.concatenate([Xdot, Y]), want, cl_blocks)
            n += 1
            if ratio > worst_all[0]:
                worst_all = (ratio, block, j, f"closed loop ({kind}, t = {t:.6g})",
                             {"X": X, "p": p, "tau_d": tau_d})
    ratio, block, j, where, inp = worst_all
    text = (f"{n} seeded points (seed {seed}) over the kinds {', '.join(ADAPTATION_KINDS)}: worst "
            f"error {ratio:.3g}× the tolerance, in output {block}[{j}] of the {where}")
    if ratio > 1.0:
        cex = {f"{k}[{i}]": float(v) for k, vec in inp.items() for i, v in enumerate(vec)}
        return Finding(Verdict.REFUTED, text + " (> 1: the Function is not the chain there)",
                       counterexample=cex)
    return Finding(Verdict.HOLDS,
                   text + " (every output within rtol 1e-12, atol 1e-12·max(1, |block|))")


# --- (16), (23): the filters start on their inputs ------------------------------------------

def _initial_samples(rng, points):
    for _ in range(points):
        inp = sample_controller_inputs(rng, ControllerOptions())
        yield inp["x1"], inp["x2"], inp["x3"], inp["ref"], rng.uniform(0.0, 3.0, 4), inp["gains"]


def _chain_expr(symbols, chain):
    """The chain's definitions of ``symbols`` expanded into controller inputs (``chain`` or the real one)."""
    return [assemble(s, chain=chain) for s in symbols]


def _initial_check(which: str, *, initial_state, chain, points: int, seed: int) -> Finding:
    xbar2, xbar3, x2fdot = (_chain_expr(g, chain) for g in (
        (sg.xbar21, sg.xbar22), (sg.xbar31, sg.xbar32), (sg.x2fdot1, sg.x2fdot2)))
    filters = {*XC[:4]}
    args = [s for group in CONTROLLER_INPUTS.values() for s in group]
    # symbolic: x̄2 free of the filter states; x̄3 free of x3f; ẋ2f(0) = 0 when x2f(0) = x̄2(0)
    implicit = sorted({s.name for e in (xbar2 if which == "y2" else xbar3) for s in
                       e.free_symbols & (filters if which == "y2" else set(XC[2:4]))})
    if implicit:
        return Finding(Verdict.REFUTED, f"{'x̄2' if which == 'y2' else 'x̄3'} of the chain depends "
                                        f"on {', '.join(implicit)}: the initial condition "
                                        f"{'x2f(0) = x̄2(0)' if which == 'y2' else 'x3f(0) = x̄3(0)'} "
                                        "is implicit")
    start = {XC[0]: xbar2[0], XC[1]: xbar2[1]}
    rate0 = [sp.sympify(e).xreplace(start) for e in x2fdot]
    rate_evidence = ""
    if which == "y3":
        if any(r != 0 and sp.expand(r) != 0 for r in rate0):
            ev = _MpEvaluator(args, rate0)
            inp = next(_initial_samples(np.random.default_rng(seed), 1))
            vals = ev(np.concatenate([inp[0], inp[1], inp[2], inp[3], np.zeros(4), inp[4], inp[5]]))
            return Finding(Verdict.REFUTED,
                           f"ẋ2f(0) of the chain with x2f(0) = x̄2(0) is not 0 (e.g. {vals.tolist()} "
                           "at the counterexample), so x̄3(0), which depends on ẋ2f through Φ1, "
                           "is not the value of (23)'s start",
                           counterexample={f"{k}[{i}]": float(v) for k, vec in zip(
                               ("x1", "x2", "x3", "ref", "ahat0", "gains"), inp)
                               for i, v in enumerate(vec)})
        rate_evidence = ("; symbolically ẋ2f = 0 at x2f = x̄2 and x̄3 does not depend on x3f, "
                         "so x̄3(0) is explicit, evaluated with ẋ2f(0) = 0")
    f = initial_state or initial_state_function()
    target = _MpEvaluator(args, xbar2 if which == "y2" else xbar3)
    rng = np.random.default_rng(seed)
    worst, n, cex = 0.0, 0, None
    for x1, x2, x3, ref, ahat0, gains in _initial_samples(rng, points):
        xc0 = np.asarray(f(x1, x2, x3, ref, ahat0, gains), dtype=float).ravel()
        want = target(np.concatenate([x1, x2, x3, ref, xc0, gains]))
        got = xc0[0:2] if which == "y2" else xc0[2:4]
        err = float(np.max(np.abs(got - want) / (RTOL * np.maximum(1.0, np.abs(want)))))
        n += 1
        if not np.isfinite(err) or err > worst:
            worst = err if np.isfinite(err) else np.inf
            cex = (x1, x2, x3, ref, ahat0, gains, got - want)
    name = "y2(0) = x2f(0) − x̄2(0)" if which == "y2" else "y3(0) = x3f(0) − x̄3(0)"
    text = (f"{name} at {n} seeded initial conditions (seed {seed}): largest |{which}(0)| is "
            f"{worst:.3g}× the tolerance 1e-12·max(1, |x̄|)" + rate_evidence)
    if worst > 1.0:
        x1, x2, x3, ref, ahat0, gains, y = cex
        return Finding(Verdict.REFUTED, text + f"; {which}(0) = {y.tolist()} at the counterexample",
                       counterexample={f"{k}[{i}]": float(v) for k, vec in zip(
                           ("x1", "x2", "x3", "ref", "ahat0", "gains"),
                           (x1, x2, x3, ref, ahat0, gains)) for i, v in enumerate(vec)})
    return Finding(Verdict.HOLDS, text + "; x̄2 of the chain does not depend on the filter "
                                         "states, so x2f(0) = x̄2(0) is explicit"
                   if which == "y2" else text)


@check("eq16-initial", claim="(16)'s initial condition x2f(0) = x̄2(0), as the simulator starts the "
                             "filter, gives y2(0) = x2f(0) − x̄2(0) = 0 of (28)",
       method="x̄2 of the chain is free of x2f, x3f (explicit start); the simulator's xc(0) "
              "(initial_state_function) against the chain's x̄2 (mpmath, 30 digits) at 20 "
              "seeded initial conditions, within 1e-12·max(1, |x̄2|)", order=16.2)
def check_eq16_initial(*, initial_state: ca.Function | None = None, chain: Mapping | None = None,
                       points: int = 20, seed: int = 0) -> Finding:
    """y2(0) = 0 with the simulator's initial controller state.

    Parameters
    ----------
    initial_state
        ``(x1, x2, x3, ref, ahat0, gains) -> xc0`` (default
        :func:`~dsclab.design.functions.initial_state_function`).
    chain
        The chain map giving x̄2 (default the real chain).

    Examples
    --------
    >>> check_eq16_initial(points=2).verdict.value
    'holds'
    """
    return _initial_check("y2", initial_state=initial_state, chain=chain, points=points, seed=seed)


@check("eq23-initial", claim="(23)'s initial condition x3f(0) = x̄3(0), as the simulator starts the "
                             "filter, gives y3(0) = x3f(0) − x̄3(0) = 0 of (29); x̄3(0) is well "
                             "defined from x2f(0) = x̄2(0) (ẋ2f(0) = 0 in Φ1)",
       method="symbolically ẋ2f of the chain vanishes at x2f = x̄2 and x̄3 is free of x3f; the "
              "simulator's xc(0) against the chain's x̄3 at x2f = x2f(0) (mpmath, 30 digits) at "
              "20 seeded initial conditions, within 1e-12·max(1, |x̄3|)", order=23.2)
def check_eq23_initial(*, initial_state: ca.Function | None = None, chain: Mapping | None = None,
                       points: int = 20, seed: int = 0) -> Finding:
    """y3(0) = 0 with the simulator's initial controller state.

    Parameters
    ----------
    initial_state
        ``(x1, x2, x3, ref, ahat0, gains) -> xc0`` (default
        :func:`~dsclab.design.functions.initial_state_function`).
    chain
        The chain map giving x̄2, ẋ2f and x̄3 (default the real chain).

    Examples
    --------
    >>> check_eq23_initial(points=2).verdict.value
    'holds'
    """
    return _initial_check("y3", initial_state=initial_state, chain=chain, points=points, seed=seed)
