"""Theorem 1 in numbers: the constants against the symbolic formulas, the p-maximization,
the δ3/δ4 split, the verdict on the paper's and on a constructed scenario, the run margin."""

import dataclasses
import json
import math

import numpy as np
import pytest
import sympy as sp
from dsclab.design.functions import reference_derivatives
from dsclab.design.scenario import Initial, Scenario
from dsclab.design.schedule import Schedule
from dsclab.symbolic.checking import Verdict
from dsclab.symbolic.dynamics import eq2_m11, eq2_m12
from dsclab.symbolic.lyapunov import a3, a4, eq34_V1, eq35_V2
from dsclab.symbolic.stability import (
    a_sym,
    delta3,
    delta4,
    epsilon,
    k2s,
    k3s,
    k4s,
    k5s,
    tau2s,
    tau3s,
    zeta_bounds,
)
from dsclab.symbolic.symbols import GAINS, PHYSICAL, m11, m12
from dsclab.verify.sim.simulation import simulate
from dsclab.verify.studies.guarantee import (
    best_split,
    guarantee,
    time_to_reach,
    ultimate_level,
)
from dsclab.verify.studies.guarantee_run import lyapunov_along, run_margin
from dsclab.verify.studies.guarantee_sets import (
    A1_VARS,
    reference_box,
    set_matrix,
    sup_xi,
    xi_functions,
)
from dsclab.verify.studies.theorem1 import (
    _initial_signals,
    theorem1_for_scenario,
    unknown_constants,
)


def example() -> Scenario:
    """Gains for which (39) is non-vacuous in numbers: v_r = 0.5 m/s constant, started on the
    reference with exact estimates, ζ up to 0.5, and τ2, τ3 small enough to pay for p1, p2."""
    s = Scenario.paper()
    g = s.gains.replace(k1=1.0, k2=5.0, k3=4.0, **{f"gamma{j}": 1e3 for j in range(1, 5)},
                        **{f"sigma{j}": 1e-3 for j in range(1, 5)}, delta1=0.1, delta2=0.1,
                        tau2=1e-6, tau3=1e-80)
    w = 0.5 / s.physical.r
    ini = Initial(robot=(2.0, 2.0, 0.0), reference=(2.0, 2.0, 0.0), wheel_velocity=(w, w),
                  current=(0.0, 0.0), ahat=tuple(unknown_constants(s).values()))
    ref = Schedule.from_list([{"t_start": 0.0, "t_end": 60.0, "v_offset": 0.5}])
    return s.replace(name="guarantee-example", gains=g, initial=ini, reference=ref)


# --- the constants against the symbolic formulas, substituted directly -----------------

@pytest.mark.parametrize("make", [Scenario.paper, example])
def test_zeta_epsilon_V0_agree_with_the_checks_formulas(make):
    s = make()
    rep = theorem1_for_scenario(s)
    phys = dict(zip(PHYSICAL, s.physical.vector()))
    gains = dict(zip(GAINS, s.gains.vector()))
    c = unknown_constants(s)
    G = s.gains
    star = {k2s: G.k2 - 1, k3s: G.k3 - 1, k4s: G.k4 - sp.Rational(7, 4),
            k5s: G.k5 - sp.Rational(1, 2), tau2s: 1 / G.tau2 - sp.Rational(3, 4),
            tau3s: 1 / G.tau3 - sp.Rational(1, 2)}
    M = np.array([[float(eq2_m11().subs(phys)), float(eq2_m12().subs(phys))],
                  [float(eq2_m12().subs(phys)), float(eq2_m11().subs(phys))]])
    NK = np.diag([s.physical.n1 * s.physical.kt1, s.physical.n2 * s.physical.kt2])
    M_m = min(np.linalg.eigvals(np.linalg.solve(M, NK)).real)
    want = [float(b.subs({**phys, **gains, **star})) for b in
            zeta_bounds(M_m=sp.Float(M_m), L_aM=sp.Float(max(s.physical.la1, s.physical.la2)))]
    np.testing.assert_allclose([v for _, v in rep.zeta_entries], want, rtol=1e-12)
    eps = epsilon().subs({**gains, delta3: 0, delta4: 0, **dict(zip(a_sym, c.values()))})
    np.testing.assert_allclose(rep.epsilon_min, float(eps), rtol=1e-12)
    init = _initial_signals(s)
    V = (eq34_V1() + eq35_V2().subs({m11: eq2_m11(), m12: eq2_m12()})).subs(
        {a3: c[a3], a4: c[a4]}).subs(phys).subs(gains).subs(init)
    np.testing.assert_allclose(rep.V0, float(V), rtol=1e-9, atol=1e-12)


# --- the δ3/δ4 split -------------------------------------------------------------------

@pytest.mark.parametrize("p1,p2", [(0.0, 0.0), (3.0, 0.5), (10.0, 20.0)])
def test_best_split_is_the_max_over_a_dense_grid(p1, p2):
    kw = dict(z_cap=0.6, c2=5.0, c3=8.0, eps0=0.3, m=2.0)
    best = best_split(p1=p1, p2=p2, **kw)
    z = np.linspace(1e-9, kw["z_cap"], 200001)
    margin = (2 * kw["m"] * z - kw["eps0"] - p1**2 / (4 * (kw["c2"] - z))
              - p2**2 / (4 * (kw["c3"] - z)))
    assert best.margin == pytest.approx(margin.max(), rel=1e-9, abs=1e-9)
    # the split is consistent: τ2* = c2 − p1²/(2δ3) equals ζ, ε = ε0 + (δ3 + δ4)/2
    if p1 > 0:
        assert kw["c2"] - p1**2 / (2 * best.delta3) == pytest.approx(best.zeta, rel=1e-9)
    assert best.epsilon == pytest.approx(kw["eps0"] + (best.delta3 + best.delta4) / 2)


def test_best_split_flips_with_p():
    kw = dict(z_cap=0.6, c2=5.0, c3=8.0, eps0=0.3, m=2.0)
    assert best_split(p1=1.0, p2=1.0, **kw).margin > 0
    assert best_split(p1=10.0, p2=1.0, **kw).margin < 0
    assert best_split(p1=math.inf, p2=1.0, **kw).margin == -math.inf


def test_ultimate_level_and_time_on_a_linear_case():
    # r → 0 makes min(μ − V_p) = μ: V̇ = −2ζV + ε, V_ult = ε/(2ζ), V(t) − V_ult decays like e^(−2ζt)
    kw = dict(k1=1.0, r=1e-30, v_min=1.0)
    ul = ultimate_level(zeta=0.25, eps=1.0, mu=100.0, **kw)
    assert ul == pytest.approx(2.0, rel=1e-12)
    t = time_to_reach(V0=12.0, target=3.0, zeta=0.25, eps=1.0, **kw)
    assert t == pytest.approx(2 * math.log(10.0 / 1.0), rel=1e-8)
    assert ultimate_level(zeta=0.25, eps=1.0, mu=1.5, **kw) == math.inf   # above the level


# --- p1, p2 ----------------------------------------------------------------------------

@pytest.mark.slow
def test_p1_is_at_least_a_dense_random_sample_on_A1():
    s = Scenario.paper()
    mu = 0.5
    b = sup_xi(s, 1, mu=mu, mu_star=40 / 27, starts=6, seed=1)
    rng = np.random.default_rng(7)
    n = len(A1_VARS)
    N = 20000
    d = rng.normal(size=(N, n))
    w = d / np.linalg.norm(d, axis=1, keepdims=True) * rng.uniform(size=(N, 1)) ** (1 / n)
    Q = set_matrix(s, 1)
    lam, U = np.linalg.eigh(Q)
    T = math.sqrt(2 * mu) * (U / np.sqrt(lam)) @ U.T
    a = list(unknown_constants(s).values())
    z = T @ w.T
    z[7] = a[0] - z[7]                      # â = a − ã on the ã rows
    z[8] = a[1] - z[8]
    lo, hi = reference_box(s)
    ref = lo[:, None] + (hi - lo)[:, None] * rng.uniform(size=(5, N))
    f1 = xi_functions()[0].map(N)
    P = np.tile(np.asarray(s.physical.vector(), float)[:, None], (1, N))
    G = np.tile(np.asarray(s.gains.vector(), float)[:, None], (1, N))
    sampled = np.max(np.linalg.norm(np.asarray(f1(z, ref, P, G)), axis=0))
    assert b.value >= sampled * (1 - 1e-9)
    assert "IPOPT" in b.method and b.starts == 6
    # the maximizer is in A1
    x = np.array([b.argmax[v.name] for v in A1_VARS])
    x[7:9] = np.array(a[:2]) - x[7:9]
    assert x @ Q @ x <= 2 * mu * (1 + 1e-6)


def test_p_is_infinite_at_and_above_mu_star():
    b = sup_xi(Scenario.paper(), 1, mu=40 / 27, mu_star=40 / 27)
    assert math.isinf(b.value) and "μ*" in b.reason and b.describe().startswith("p1 = ∞ (unbounded")


@pytest.mark.slow
def test_xi_from_the_symbolic_pieces_is_minus_dxbar_dt_along_a_run():
    s = Scenario.paper().with_noise(False).with_simulation(duration=20.0)
    tr = simulate(s)
    f1, f2 = xi_functions()
    n = tr.n
    y2, y3 = tr.x2f - tr.xbar2, tr.x3f - tr.xbar3
    hi = np.asarray(reference_derivatives(s.reference).map(n)(tr.t[None, :]))
    ref = np.vstack([tr.ref[3:6], hi[:2]])
    P = np.tile(np.asarray(s.physical.vector(), float)[:, None], (1, n))
    G = np.tile(np.asarray(s.gains.vector(), float)[:, None], (1, n))
    X1 = np.asarray(f1.map(n)(np.vstack([tr.S1[:2], tr.S13, tr.S2, y2, tr.ahat[:2]]), ref, P, G))
    X2 = np.asarray(f2.map(n)(np.vstack([tr.S1[:2], tr.S13, tr.S2, tr.S3, y2, y3,
                                         tr.ahat[:3]]), ref, tr.tau_d, P, G))
    fd1 = -np.gradient(tr.xbar2, tr.t, axis=1)
    fd2 = -np.gradient(tr.xbar3, tr.t, axis=1)
    smooth = (tr.t > 16.0) & (tr.t < 19.9)        # one segment, away from the schedule's joints
    for X, fd in ((X1, fd1), (X2, fd2)):
        np.testing.assert_allclose(X[:, smooth], fd[:, smooth], rtol=1e-4,
                                   atol=1e-4 * np.abs(fd[:, smooth]).max())


# --- the run ---------------------------------------------------------------------------

def test_run_margin_flips_on_crafted_data():
    t = np.linspace(0, 1, 5)
    V, Vp = np.full(5, 2.0), np.zeros(5)
    ok = run_margin(t, V=V, Vp=Vp, Vdot=np.full(5, -1.0), zeta=0.25, eps=0.0)
    assert ok.holds and ok.worst == pytest.approx(0.0)
    Vdot = np.full(5, -1.0)
    Vdot[3] = -0.5                            # the bound is −2·0.25·2 = −1: violated at t[3]
    bad = run_margin(t, V=V, Vp=Vp, Vdot=Vdot, zeta=0.25, eps=0.0)
    assert not bad.holds and bad.t_worst == t[3] and bad.worst == pytest.approx(-0.5)
    assert bad.share_violated == pytest.approx(0.2)


@pytest.mark.slow
def test_V_along_the_run_starts_at_V0_and_its_rate_matches_finite_differences():
    s = Scenario.paper().with_noise(False).with_simulation(duration=20.0)
    tr = simulate(s)
    d = lyapunov_along(s, tr)
    assert d["V"][0] == pytest.approx(theorem1_for_scenario(s).V0, rel=1e-12)
    # a finite difference of V ≈ 1.2e12 cannot resolve V̇; V − ã4²/(2γ4) can be checked instead
    c = unknown_constants(s)
    big = (c[a4] - tr.ahat[3])**2 / (2 * s.gains.gamma4)
    rest_fd = np.gradient(d["V"] - big, tr.t)
    big_rate = -(c[a4] - tr.ahat[3]) * np.gradient(tr.ahat[3], tr.t) / s.gains.gamma4
    sel = (tr.t > 16.0) & (tr.t < 19.9)
    np.testing.assert_allclose(d["Vdot"][sel], (rest_fd + big_rate)[sel], rtol=2e-2,
                               atol=2e-2 * np.abs(d["Vdot"][sel]).max())


# --- the verdicts ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def paper_guarantee():
    return guarantee(Scenario.paper(), starts=2)


@pytest.mark.slow
def test_paper_gives_no_useful_bound(paper_guarantee):
    g = paper_guarantee
    rep = theorem1_for_scenario(Scenario.paper())
    assert g.verdict == Verdict.REFUTED and not g.covered and g.ultimate is None
    assert g.theorem1.zeta_max == pytest.approx(5e-14, rel=1e-12) == rep.zeta_max
    assert g.level.mu == pytest.approx(0.9 * 40 / 27)
    assert g.verdict_line().startswith("Theorem 1 gives no useful bound for this scenario")
    assert "sigma4 gamma4/2" in g.verdict_line() and "V(0) = 1.2e+12 > μ* = 1.48" in g.verdict_line()
    d = json.loads(json.dumps(g.to_dict(), allow_nan=False))
    assert d["covered"] is False and d["conservatism"] is None
    assert d["run"]["worst"] == pytest.approx(g.run.worst)
    assert d["run_verdict"] == ("numeric only" if g.run.holds else "refuted")
    # a run that breaks the inequality flips the run verdict
    bad = run_margin([0.0, 1.0], V=[1.0, 1.0], Vp=[0.0, 0.0], Vdot=[0.0, 5.0], zeta=0.1, eps=1.0)
    assert dataclasses.replace(g, run=bad).run_verdict == Verdict.REFUTED
    assert "violated" in dataclasses.replace(g, run=bad).to_table()
    assert "no bound" in g.to_table()


@pytest.mark.slow
def test_constructed_gains_make_the_guarantee_non_vacuous():
    g = guarantee(example(), starts=2)
    assert g.verdict == Verdict.HOLDS_IF and g.covered
    assert g.best.works and g.best.split.margin > 0
    assert g.ultimate["position_error"] == pytest.approx(
        math.sqrt(2 * 0.15 * g.ultimate["level"]), rel=1e-12)
    assert g.ultimate["level"] < g.best.mu
    assert "IPOPT lower bounds" in g.condition
    # the same gains with the paper's τ3 cannot pay for p2: the verdict flips
    s = example()
    h = guarantee(s.replace(gains=s.gains.replace(tau3=0.01)), starts=2)
    assert h.verdict == Verdict.REFUTED and not h.covered


def test_bad_options_raise():
    with pytest.raises(ValueError):
        guarantee(Scenario.paper(), mu=-1.0)
    with pytest.raises(ValueError):
        guarantee(Scenario.paper(), mu=math.inf)
    with pytest.raises(ValueError):
        guarantee(Scenario.paper(), starts=0)
