"""Tests of :mod:`dsclab.design.functions`: the CasADi plant, controller and reference.

Differential tests against direct SymPy evaluation of :mod:`dsclab.symbolic`, the
closed form of α2 against quadrature of the printed integral (14), and the
reference schedule against the formulas printed in Section IV of the paper.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
import sympy as sp
from scipy.integrate import quad

from dsclab.design.functions import (controller_function, controller_initial_state,
                                     plant_function, reference_function)
from dsclab.design.scenario import Scenario
from dsclab.design.translate import lambdify_casadi
from dsclab.symbolic.controller import (CONTROLLER_INPUTS, DIAGNOSTICS, U_OUT, XC_DOT,
                                        controller_chain)
from dsclab.symbolic.error_surfaces import eq12_S13
from dsclab.symbolic.plant import PLANT_INPUTS, plant_rhs
from dsclab.symbolic.signals import S12, S13, Sb13
from dsclab.symbolic.symbols import k1, v_r
from dsclab.symbolic.virtual_control import eq14_alpha2, eq14_alpha2_integral, eta

N_POINTS = 50
PAPER = Scenario.paper()


def _flat(outputs) -> np.ndarray:
    return np.concatenate([np.asarray(o, dtype=float).ravel() for o in outputs])


# --- plant (6)-(8) -----------------------------------------------------------------------

def _random_plant_inputs(rng) -> dict[str, np.ndarray]:
    """States and inputs of the size seen in the paper's run; parameters ±50 % around Section IV."""
    return {
        "x1": np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-math.pi, math.pi)]),
        "x2": rng.uniform(-5, 5, 2),        # wheel speeds, rad/s (0.5 m/s is 3.3 rad/s)
        "x3": rng.uniform(-3, 3, 2),        # armature currents, A
        "u": rng.uniform(-12, 12, 2),       # voltages, V
        "tau_d": rng.uniform(-2, 2, 2),     # disturbance torques, N·m
        "phys": PAPER.physical.vector() * rng.uniform(0.5, 1.5, 22),
    }


def test_plant_function_matches_sympy(rng):
    f = plant_function()
    rhs = plant_rhs()
    symbols = [s for group in PLANT_INPUTS.values() for s in group]
    assert f.name_in() == list(PLANT_INPUTS)
    got, want = [], []
    for _ in range(N_POINTS):
        inputs = _random_plant_inputs(rng)
        got.append(_flat(f(*inputs.values())))
        values = np.concatenate(list(inputs.values()))
        subs = {s: sp.Float(float(v)) for s, v in zip(symbols, values, strict=True)}
        want.append([float(e.xreplace(subs)) for e in rhs])
    # SymPy's 53-bit Float arithmetic and CasADi's doubles evaluate the same formulas in a
    # different order; M⁻¹ is well conditioned (m11 ≫ |m12|), so the two agree to ~1e-15
    # relative.  rtol 1e-10 is loose for rounding but tight against any wrong term;
    # atol 1e-12 covers components that cancel to ~0 (e.g. ẋ11 when cos θ ≈ 0).
    np.testing.assert_allclose(np.array(got), np.array(want), rtol=1e-10, atol=1e-12)


# --- controller (10)-(27) ----------------------------------------------------------------

def _random_controller_inputs(rng) -> dict[str, np.ndarray]:
    """Signals of the size seen in the paper's run; gains within ×0.5..×2 of Section IV."""
    ref = np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-math.pi, math.pi),
                    rng.uniform(0.05, 1.0),          # v_r > 0 (Assumption 3)
                    rng.uniform(-0.5, 0.5),          # ω_r
                    rng.uniform(-0.5, 0.5)])         # v̇_r
    x1 = ref[:3] + np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-2, 2)])
    return {
        "x1": x1,                                    # tracking errors up to 1 m, 2 rad
        "x2": rng.uniform(-5, 5, 2),                 # wheel speeds, rad/s
        "x3": rng.uniform(-3, 3, 2),                 # currents, A
        "ref": ref,
        "xc": np.concatenate([rng.uniform(-5, 5, 2),     # x2f
                              rng.uniform(-3, 3, 2),     # x3f
                              rng.uniform(0, 10, 2),     # â1 ≈ a1 = 1/r, â2 ≈ a2 = R/r
                              rng.uniform(0, 1e-2, 1),   # â3 (γ3 = 1e-5 keeps it small)
                              rng.uniform(0, 1e-6, 1)]), # â4 (γ4 = 1e-10)
        "gains": PAPER.gains.vector() * rng.uniform(0.5, 2.0, 17),
    }


def _chain_in_floats(inputs: dict[str, np.ndarray]) -> dict[sp.Symbol, float]:
    """Evaluate the controller chain one definition at a time, in plain Python floats."""
    values = {}
    for name, symbols in CONTROLLER_INPUTS.items():
        values.update({s: float(v) for s, v in zip(symbols, inputs[name], strict=True)})
    for definition in controller_chain():
        subs = {s: sp.Float(values[s]) for s in definition.expr.free_symbols}
        values[definition.symbol] = float(definition.expr.xreplace(subs))
    return values


def test_controller_function_matches_sympy_chain(rng):
    f = controller_function()
    groups = {"u": U_OUT, "xc_dot": XC_DOT, **DIAGNOSTICS}
    assert f.name_in() == list(CONTROLLER_INPUTS)
    assert f.name_out() == list(groups)
    got = {name: [] for name in groups}
    want = {name: [] for name in groups}
    for _ in range(N_POINTS):
        inputs = _random_controller_inputs(rng)
        out = f(*inputs.values())
        values = _chain_in_floats(inputs)
        for k, (name, symbols) in enumerate(groups.items()):
            got[name].append(np.asarray(out[k], dtype=float).ravel())
            want[name].append([values[s] for s in symbols])
    for name in groups:
        # The reference rounds every intermediate signal to a double, CasADi keeps its own
        # operation order; both are double evaluations of the same chain (measured ≤ 1e-14
        # relative).  Cancellations (S2 = x2 − x2f, the factor
        # (1 + k1 v_r S11/(1 + (k1 S12 v_r)²))⁻¹ of h2) can amplify those ulps, so rtol is
        # 1e-10; a wrong term would still be an O(1) relative error.  atol 1e-10 covers
        # outputs that cancel to ~0 from terms of size ≲ 1e4 (the cubic terms of h1, h2).
        np.testing.assert_allclose(np.array(got[name]), np.array(want[name]),
                                   rtol=1e-10, atol=1e-10, err_msg=name)


# --- α2 of (14): closed form vs. quadrature, continuity through S13 = 0 -----------------

def _alpha2_by_quadrature(s12: float, s13: float, gain: float, vr: float) -> float:
    integral = eq14_alpha2_integral()
    (var, lo, hi), = integral.limits
    assert (var, lo, hi) == (eta, 0, 1)
    integrand = sp.lambdify([eta, S12, S13, k1, v_r], integral.function, "math")
    value, error = quad(integrand, 0.0, 1.0, args=(s12, s13, gain, vr),
                        epsabs=1e-14, epsrel=1e-13)
    assert error < 1e-13
    return value


def _alpha2_casadi() -> ca.Function:
    args = [S12, S13, k1, v_r]
    sx = [ca.SX.sym(s.name) for s in args]
    out = lambdify_casadi(args, [eq14_alpha2()])(*sx)[0]
    d_out = ca.jacobian(out, sx[1])
    return ca.Function("alpha2", sx, [out, d_out])


def _alpha2_points(rng) -> list[tuple[float, float, float, float]]:
    points = []
    near_zero = [0.0, -0.0, 1e-9, -1e-9, 3e-10, -7e-12, 1e-300]
    for i in range(40):
        s13 = near_zero[i] if i < len(near_zero) else float(rng.uniform(-3, 3))
        if i % 5 == 4:
            s13 = float(rng.uniform(-1e-9, 1e-9))          # within 1e-9 of 0
        points.append((float(rng.uniform(-2, 2)), s13, float(rng.uniform(0.1, 3)),
                       float(rng.uniform(0.05, 1))))
    return points


def test_alpha2_closed_form_matches_quadrature(rng):
    points = _alpha2_points(rng)
    alpha2 = eq14_alpha2()
    f = _alpha2_casadi()
    by_quad = [_alpha2_by_quadrature(*p) for p in points]
    by_sympy = [float(alpha2.evalf(subs={S12: p[0], S13: p[1], k1: p[2], v_r: p[3]}))
                for p in points]
    by_casadi = [float(f(*p)[0]) for p in points]
    # The integrand is an entire function of η; adaptive Gauss–Kronrod reaches ~1e-16, the
    # closed form sinc(S13/2) cos(S13/2 − φ) is exact (sum-to-product), so both agree to a
    # few ulps of O(1) values.
    np.testing.assert_allclose(by_sympy, by_quad, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(by_casadi, by_quad, rtol=1e-12, atol=1e-14)


def test_alpha2_is_continuous_through_zero():
    f = _alpha2_casadi()
    s12, gain, vr = 0.7, 3.0, 0.5
    # The grid crosses the Taylor switch of sinc at |S13/2| = 1e-4 on both sides.
    h = 1e-6
    grid = np.arange(-1000, 1001) * h
    values, slopes = np.array([[float(v) for v in f(s12, s, gain, vr)] for s in grid]).T
    assert np.all(np.isfinite(values)) and np.all(np.isfinite(slopes))
    # α2 = ∫₀¹ cos(−φ + η S13) dη has |∂α2/∂S13| ≤ ∫η = 1/2 and |∂²α2/∂S13²| ≤ ∫η² = 1/3,
    # so neighbours may differ by at most h/2 (values) and h/3 (slopes); the slack is
    # rounding: 1e-15 for O(1) values, 2e-12 for AD of sin(x)/x just above the switch.
    assert np.max(np.abs(np.diff(values))) <= h / 2 + 1e-15
    assert np.max(np.abs(np.diff(slopes))) <= h / 3 + 2e-12
    # Sharper: a first-order Taylor step predicts each neighbour to h²/6 (+ rounding).
    predicted = values[:-1] + h * slopes[:-1]
    assert np.max(np.abs(values[1:] - predicted)) <= h**2 / 6 + 1e-15


@pytest.mark.parametrize("s12", [-1.3, 0.0, 0.4])
def test_alpha2_derivative_at_zero_is_finite(s12):
    gain, vr = 3.0, 0.5
    value, slope = (float(v) for v in _alpha2_casadi()(s12, 0.0, gain, vr))
    phi = math.atan(gain * s12 * vr)
    # At S13 = 0: α2 = cos φ and ∂α2/∂S13 = −∫η sin(−φ) dη = sin(φ)/2 (double rounding only).
    np.testing.assert_allclose([value, slope], [math.cos(phi), math.sin(phi) / 2],
                               rtol=1e-15, atol=1e-16)


def test_sin_identity_of_the_proof(rng):
    """sin(S̄13) = −sin(arctan(k1 S12 v_r)) + S13 α2, with S13 = S̄13 + arctan(k1 S12 v_r)."""
    args = [Sb13, S12, k1, v_r]
    phi = sp.atan(k1 * S12 * v_r)
    lhs = sp.sin(Sb13)
    rhs = -sp.sin(phi) + (S13 * eq14_alpha2()).subs(S13, eq12_S13())
    sx = [ca.SX.sym(s.name) for s in args]
    f = ca.Function("identity", sx, lambdify_casadi(args, [lhs, rhs])(*sx))
    got_lhs, got_rhs = [], []
    for i in range(N_POINTS):
        s12, gain, vr = rng.uniform(-2, 2), rng.uniform(0.1, 3), rng.uniform(0.05, 1)
        sb13 = rng.uniform(-math.pi, math.pi)
        if i % 5 == 0:       # S13 exactly 0 (same atan on both sides) or within 1e-9 of it
            sb13 = -math.atan(gain * s12 * vr) + (0.0 if i % 10 == 0 else rng.uniform(-1e-9, 1e-9))
        left, right = (float(v) for v in f(sb13, s12, gain, vr))
        got_lhs.append(left)
        got_rhs.append(right)
    # Both sides are O(1) and computed in double; |S13| ≤ ~5 multiplies the error of α2.
    np.testing.assert_allclose(got_rhs, got_lhs, rtol=0, atol=1e-12)


# --- initial controller state, (16) and (23) -------------------------------------------

def _initial_cases(rng):
    s = PAPER
    ref0 = [*s.initial.reference, *s.reference.evaluate(0.0)]
    yield (s.initial.robot, s.initial.wheel_velocity, s.initial.current, ref0, s.initial.ahat,
           s.gains.vector())
    for _ in range(10):
        inputs = _random_controller_inputs(rng)
        yield (inputs["x1"], inputs["x2"], inputs["x3"], inputs["ref"], inputs["xc"][4:],
               inputs["gains"])


def test_controller_initial_state_starts_filters_at_their_inputs(rng):
    f = controller_function()
    names = f.name_out()
    for x1, x2, x3, ref, ahat0, gains in _initial_cases(rng):
        xc0 = controller_initial_state(x1, x2, x3, ref, ahat0, gains)
        out = dict(zip(names, (np.asarray(o, dtype=float).ravel()
                               for o in f(x1, x2, x3, ref, xc0, gains))))
        # x2f(0) = x̄2(0), x3f(0) = x̄3(0), evaluated at xc0 itself.  The same compiled
        # expressions on the same inputs give the same bits, hence exact equality.
        np.testing.assert_array_equal(xc0[0:2], out["xbar2"])
        np.testing.assert_array_equal(xc0[2:4], out["xbar3"])
        np.testing.assert_array_equal(xc0[4:8], np.asarray(ahat0, dtype=float))
        np.testing.assert_array_equal(out["xc_dot"][0:4], np.zeros(4))


# --- reference (9) with the Section IV schedule -----------------------------------------

def _paper_schedule(t: float) -> tuple[float, float, float]:
    """Section IV of the paper, as printed (v̇_r differentiated by hand)."""
    pi = math.pi
    if t < 5:
        v, w, vdot = 0.25 * (1 - math.cos(pi * t / 5)), 0.0, 0.25 * pi / 5 * math.sin(pi * t / 5)
    elif t < 10:
        v, w, vdot = 0.5, 0.0, 0.0
    elif t < 15:
        v, w, vdot = 0.25 * (1 + math.cos(pi * t / 5)), 0.0, -0.25 * pi / 5 * math.sin(pi * t / 5)
    elif t < 30:
        v = 0.25 * (1 - math.cos(2 * pi * t / 15))
        w, vdot = v / 5, 0.25 * 2 * pi / 15 * math.sin(2 * pi * t / 15)
    elif t < 45:
        v = 0.25 * (1 - math.cos(2 * pi * t / 15))
        w, vdot = -v / 5, 0.25 * 2 * pi / 15 * math.sin(2 * pi * t / 15)
    elif t < 50:
        v, w, vdot = 0.25 * (1 + math.cos(pi * t / 5)), 0.0, -0.25 * pi / 5 * math.sin(pi * t / 5)
    else:
        v, w, vdot = 0.5, 0.0, 0.0
    return v, w, vdot


SEGMENTS = [(0, 5), (5, 10), (10, 15), (15, 30), (30, 45), (45, 50), (50, 60)]
BOUNDARIES = [5.0, 10.0, 15.0, 30.0, 45.0, 50.0]


@pytest.fixture(scope="module")
def reference():
    return reference_function(PAPER.reference)


def _zr(reference, t: float) -> np.ndarray:
    return np.asarray(reference(t, [0.0, 0.0, 0.0])[0], dtype=float).ravel()


@pytest.mark.parametrize(("t0", "t1"), SEGMENTS, ids=[f"{a}-{b}s" for a, b in SEGMENTS])
def test_reference_matches_paper_formulas(reference, rng, t0, t1):
    times = [float(t0), *np.sort(rng.uniform(t0, t1, 8))]
    got = np.array([_zr(reference, t) for t in times])
    want = np.array([_paper_schedule(t) for t in times])
    # Same formulas, rewritten (offset + amplitude cos(2πt/T)): a few ulps of O(1) values.
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-15)


def test_reference_vdot_is_derivative_of_v(reference, rng):
    h = 1e-5
    for t0, t1 in SEGMENTS:
        for t in rng.uniform(t0 + 10 * h, t1 - 10 * h, 5):
            fd = (_zr(reference, t + h)[0] - _zr(reference, t - h)[0]) / (2 * h)
            # Central difference: truncation h²|v'''|/6 ≤ 1e-12, rounding ε|v|/h ≈ 1e-11.
            np.testing.assert_allclose(_zr(reference, t)[2], fd, rtol=0, atol=1e-9)


@pytest.mark.parametrize("boundary", BOUNDARIES)
def test_reference_is_continuous_at_segment_boundaries(reference, boundary):
    delta = 1e-9
    left, at, right = (_zr(reference, boundary + s * delta) for s in (-1, 0, 1))
    # v_r, ω_r, v̇_r all have slopes ≤ 0.2 /s, so a continuous schedule moves by ≤ 2e-10
    # over δ = 1e-9 s; a jump at a boundary would be ≥ 0.05.
    np.testing.assert_allclose(left, at, rtol=0, atol=1e-9)
    np.testing.assert_allclose(right, at, rtol=0, atol=1e-9)


def test_reference_robot_follows_eq9(reference):
    xr = [0.3, -1.2, 0.8]
    zr, xr_dot = (np.asarray(o, dtype=float).ravel() for o in reference(20.0, xr))
    v, w, _ = zr
    # (9): ẋ_r = v_r cos θ_r, ẏ_r = v_r sin θ_r, θ̇_r = ω_r, a few ulps.
    np.testing.assert_allclose(xr_dot, [v * math.cos(0.8), v * math.sin(0.8), w],
                               rtol=1e-15, atol=1e-16)
    # After the last segment its formula continues.
    np.testing.assert_allclose(_zr(reference, 65.0), [0.5, 0.0, 0.0], rtol=0, atol=1e-15)


# --- actuator limits (dsclab.symbolic.saturation) ------------------------------------------

#: Limits near the median |u| at the random points (their filter states are far from x̄2,
#: x̄3, so u reaches 1e4..1e7 V): about half the points are clamped, half are not.
U_LIM = (5e4, 6e4)

def _limited(**kw):
    from dsclab.design.limits import ActuatorLimits
    return ActuatorLimits(**kw)


def test_no_limits_give_the_same_functions():
    """None and an inactive ActuatorLimits give today's Functions from the same caches."""
    assert controller_function(limits=_limited()) is controller_function()
    assert controller_function(limits=_limited(i_max=(2.0, 2.0))) is controller_function()
    assert plant_function(limits=_limited()) is plant_function()
    assert plant_function(limits=_limited(u_max=(12.0, 12.0))) is plant_function()
    assert controller_function(limits=_limited(u_max=(12.0, 12.0))) is not controller_function()


def test_controller_clamps_u_and_keeps_the_rest(rng):
    """u is clip(u of (26), ±u_max) per wheel; every other output is the unlimited one
    (exactly: the clamp is the last operation on u and changes no other signal)."""
    u_max = U_LIM
    free, lim = controller_function(), controller_function(limits=_limited(u_max=u_max))
    beyond = within = 0
    for _ in range(N_POINTS):
        inputs = _random_controller_inputs(rng)
        a, b = free(*inputs.values()), lim(*inputs.values())
        u = np.asarray(a[0], dtype=float).ravel()
        np.testing.assert_array_equal(np.asarray(b[0]).ravel(), np.clip(u, np.negative(u_max), u_max))
        for k in range(1, len(a)):
            np.testing.assert_array_equal(np.asarray(a[k]), np.asarray(b[k]))
        beyond += int(np.any(np.abs(u) > u_max))
        within += int(np.all(np.abs(u) < u_max))
    assert beyond > 5 and within > 5      # both branches were exercised


def test_freeze_zeroes_the_adaptation_while_clamped_and_only_then(rng):
    free = controller_function()
    frozen = controller_function(limits=_limited(u_max=U_LIM, freeze_adaptation=True))
    seen = set()
    for _ in range(N_POINTS):
        inputs = _random_controller_inputs(rng)
        a, b = free(*inputs.values()), frozen(*inputs.values())
        u = np.asarray(a[0], dtype=float).ravel()
        xa, xb = np.asarray(a[1]).ravel(), np.asarray(b[1]).ravel()
        np.testing.assert_array_equal(xa[:4], xb[:4])          # the filters go on
        clamped = bool(np.any(np.abs(u) > U_LIM))
        seen.add(clamped)
        if clamped:
            assert np.all(xb[4:] == 0.0) and np.any(xa[4:] != 0.0)
        else:
            np.testing.assert_array_equal(xa[4:], xb[4:])
    assert seen == {True, False}


def test_plant_current_limit_holds_the_current_only_when_pushed_out(rng):
    i_max = (1.5, 2.0)
    free, lim = plant_function(), plant_function(limits=_limited(i_max=i_max))
    cases = 0
    for _ in range(N_POINTS):
        inputs = _random_plant_inputs(rng)
        inputs["x3"] = rng.choice([-1.0, 1.0], 2) * np.array(i_max) * rng.uniform(0.9, 1.1, 2)
        a, b = free(*inputs.values()), lim(*inputs.values())
        np.testing.assert_array_equal(np.asarray(a[0]), np.asarray(b[0]))
        np.testing.assert_array_equal(np.asarray(a[1]), np.asarray(b[1]))
        da, db = np.asarray(a[2]).ravel(), np.asarray(b[2]).ravel()
        for i in range(2):
            ia = inputs["x3"][i]
            held = abs(ia) >= i_max[i] and da[i] * np.sign(ia) > 0
            assert db[i] == (0.0 if held else da[i])
            cases += int(held)
    assert cases > 5


def test_closed_loop_with_limits_uses_the_clamped_u():
    from dsclab.design.functions import X_LAYOUT, Y_LAYOUT, closed_loop_function
    from dsclab.design.initial import initial_state
    s = Scenario.paper()
    X0 = initial_state(s)
    p = np.concatenate([s.physical.vector(), s.gains.vector()])
    free = closed_loop_function(s.reference)(0.0, X0, p, [0, 0])
    lim = closed_loop_function(s.reference, limits=_limited(u_max=(12.0, 12.0)))(0.0, X0, p,
                                                                                 [0, 0])
    u_free = np.asarray(free[1]).ravel()[Y_LAYOUT["u"]]
    u_lim = np.asarray(lim[1]).ravel()[Y_LAYOUT["u"]]
    assert np.max(np.abs(u_free)) > 20.0                         # the paper's 26.3 V at t = 0
    np.testing.assert_array_equal(u_lim, np.clip(u_free, -12.0, 12.0))
    ia = X_LAYOUT["x3"]
    assert not np.array_equal(np.asarray(free[0]).ravel()[ia], np.asarray(lim[0]).ravel()[ia])
