"""Linearization about the straight line: operating point, poles, exact vs finite-difference Jacobian."""

import json

import numpy as np
import pytest
from dsclab.design.functions import closed_loop_function, controller_function
from dsclab.design.scenario import Scenario
from dsclab.verify.sim.simulation import parameter_vector
from dsclab.verify.studies.analyze import analyze, filters_figure
from dsclab.verify.studies.error_dynamics import (
    ERROR_STATES,
    EquilibriumError,
    control_linearization,
    error_dynamics,
    find_equilibrium,
    straight_line,
)

V_R = 0.5
#: â at the end of the noise-free paper run (t = 60 s), rounded.
AHAT_60S = (10.585, 3.615, 0.0332, 3.5e-6)
#: Exact Jacobian vs control.linearize (central differences, eps 1e-7): |ΔA| ≤ this × max |A|.
#: Measured 1.9e-8 (σ-equilibrium, â4 ≈ 24: strongly curved) and 1e-9 (frozen â).
JAC_RTOL = 1e-6


@pytest.fixture(scope="module")
def paper():
    return Scenario.load("paper-noise-free")


@pytest.fixture(scope="module")
def states(paper):
    return analyze(paper, point="sigma-equilibrium", v_r=V_R)


@pytest.fixture(scope="module")
def frozen(paper):
    return analyze(paper, point="given", v_r=V_R, ahat=AHAT_60S)


def test_v_r_and_ahat_alone_keep_selecting_their_point(states, frozen):
    """analyze(s, v_r=...) is the σ-equilibrium, analyze(s, ahat=(...)) the given point, as before."""
    assert (states.point.kind, states.ahat, len(states.poles)) == ("sigma-equilibrium", None, 15)
    assert (frozen.point.kind, frozen.ahat, frozen.point.ahat) == ("given", AHAT_60S, AHAT_60S)


def _gains(s, **changes):
    return s.replace(gains=s.gains.replace(**changes))


def test_operating_point_is_an_equilibrium(paper, states, frozen):
    for a in (states, frozen):
        assert a.residual < 1e-9
        w = V_R / paper.physical.r          # forward speed r (v1 + v2) / 2 = v_r
        assert a.equilibrium_value("v1") == pytest.approx(w, rel=1e-12)
        assert a.equilibrium_value("v2") == pytest.approx(w, rel=1e-12)
        assert abs(a.equilibrium_value("S12")) < 1e-12
        assert abs(a.equilibrium_value("Sbar13")) < 1e-12


def test_filters_sit_on_the_virtual_controls(paper, states):
    """x2f = x̄2 and x3f = x̄3 at the operating point (the filters (16), (23) are at rest)."""
    ed = error_dynamics(paper)
    X = np.asarray(ed.lift(states.equilibrium)).ravel()
    f = controller_function(paper.controller)
    out = dict(zip(f.name_out(), f(X[0:3], X[3:5], X[5:7], np.r_[X[7:10], V_R, 0, 0], X[10:18],
                                   paper.gains.vector())))
    np.testing.assert_allclose(np.asarray(out["xbar2"]).ravel(), X[10:12], rtol=1e-12)
    np.testing.assert_allclose(np.asarray(out["xbar3"]).ravel(), X[12:14], rtol=1e-12)


def test_exact_tracking_is_not_an_equilibrium(paper, states):
    """σ-modification: â̇1 = 0 needs v_r S11 = σ1 â1, so S11 > 0 (≈ 0.013 m; Fig. 2: ≈ 0.012 m)."""
    S11, a1 = states.equilibrium_value("S11"), states.equilibrium_value("ahat1")
    assert S11 == pytest.approx(paper.gains.sigma1 * a1 / V_R, rel=1e-9)
    assert 0.01 < S11 < 0.02
    assert abs(states.equilibrium_value("ahat2")) < 1e-12


def test_paper_gains_every_pole_in_the_open_left_half_plane(states, frozen):
    assert states.stable and frozen.stable
    assert states.unstable_poles().size == 0
    assert len(states.poles) == 15 and len(frozen.poles) == 11
    assert "every pole has a negative real part" in states.report()


def test_estimate_poles_are_tiny_but_negative(paper, states):
    """The three slowest poles are about −σ_i γ_i (i = 2, 3, 4), times 1 to 3 from the coupling."""
    g = paper.gains
    slow = np.sort(np.abs(states.poles))[:3]
    leak = np.sort([g.sigma2 * g.gamma2, g.sigma3 * g.gamma3, g.sigma4 * g.gamma4])
    assert np.all(slow >= 0.99 * leak) and np.all(slow <= 4.0 * leak)
    assert states.poles.real.max() < 0.0 and states.poles.real.max() > -1e-12
    # LAPACK resolves them too: its eigenvalues agree with 50-digit mpmath
    assert states.lapack_deviation < 1e-6


def test_damping_and_natural_frequency(states):
    p = states.poles
    np.testing.assert_allclose(states.natural_frequency, np.abs(p), rtol=1e-15)
    np.testing.assert_allclose(states.damping * states.natural_frequency, -p.real, rtol=1e-12)
    assert np.all((states.damping > 0) & (states.damping <= 1 + 1e-12))


def test_slow_filter_is_reported_unstable(paper):
    """The stability test can fail: τ2 = 1 s (filter corner 1 rad/s, at the turn bandwidth)."""
    a = analyze(_gains(paper, tau2=1.0), point="sigma-equilibrium", v_r=V_R)
    assert not a.stable
    bad = a.unstable_poles()
    assert bad.size == 2 and np.all(bad.real > 0.0) and abs(bad[0].imag) > 0.5
    assert "not in the open left half plane" in a.report()


@pytest.mark.parametrize("mode", ["states", "frozen"])
def test_exact_jacobian_agrees_with_control_linearize(paper, states, frozen, mode):
    a = states if mode == "states" else frozen
    ed = error_dynamics(paper, ahat="states" if mode == "states" else AHAT_60S)
    A_fd, B_fd = control_linearization(paper, ed, a.equilibrium, v_r=V_R)
    scale = np.abs(a.A).max()
    np.testing.assert_allclose(A_fd, a.A, rtol=0, atol=JAC_RTOL * scale)
    np.testing.assert_allclose(B_fd, a.B_d, rtol=0, atol=1e-8)


def test_jacobian_at_a_perturbed_point_disagrees(paper, states):
    """The comparison can fail: linearizing 0.01 away (in x3f1) gives a different matrix."""
    ed = error_dynamics(paper)
    e = states.equilibrium.copy()
    e[ERROR_STATES.index("x3f1")] += 0.01
    A_fd, _ = control_linearization(paper, ed, e, v_r=V_R)
    assert np.abs(A_fd - states.A).max() > 1e3 * JAC_RTOL * np.abs(states.A).max()


def test_forward_differences_alone_are_coarse_here(paper, states):
    """control.linearize's own forward differences (eps 1e-6) miss by > 1 % of max |A| here."""
    ed = error_dynamics(paper)
    A_fw, _ = control_linearization(paper, ed, states.equilibrium, v_r=V_R, eps=1e-6,
                                    central=False)
    assert np.abs(A_fw - states.A).max() > 1e-2 * np.abs(states.A).max()


def test_error_dynamics_do_not_depend_on_the_world_pose(paper, states, rng):
    """Error coordinates: the same e at another pose of the robot pair has the same ė."""
    ed = error_dynamics(paper)
    e = states.equilibrium + 0.05 * rng.standard_normal(15)
    want = np.asarray(ed.f(e, [V_R, 0, 0], [0, 0])[0]).ravel()
    f = closed_loop_function(straight_line(V_R), paper.controller)
    p = parameter_vector(paper)
    for _ in range(3):
        px, py, th = rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-np.pi, np.pi)
        c, s = np.cos(th), np.sin(th)
        S11, S12, Sb13 = e[:3]
        xr = [px + c * S11 - s * S12, py + s * S11 + c * S12, th + Sb13]  # inverse of (10)
        X = np.r_[px, py, th, e[3:7], xr, e[7:15]]
        Xdot = np.asarray(f(rng.uniform(0, 100), X, p, [0, 0])[0]).ravel()
        got = np.asarray(ed.project(X)).dot(Xdot)
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)


def test_bandwidths_and_time_scales(paper, states):
    assert states.electrical_pole == pytest.approx((2.5 / 0.048, 2.5 / 0.048))
    assert states.filter_corner == pytest.approx((100.0, 100.0))
    assert 0.1 < states.bandwidth["turn"] < 10.0
    assert 10.0 < states.bandwidth["speed"] < 1000.0


def test_report_and_dict(states):
    d = json.loads(json.dumps(states.to_dict()))
    assert d["stable"] is True and len(d["poles"]) == 15
    assert d["equilibrium"]["S11"] == pytest.approx(states.equilibrium_value("S11"))
    text = states.report()
    assert "S11" in text and "ζ" in text and "bandwidth" in text


def test_out_writes_figure_and_tables(paper, tmp_path):
    a = analyze(paper, v_r=V_R, ahat=AHAT_60S, out=tmp_path)
    assert (tmp_path / "filters.png").stat().st_size > 10_000
    assert json.loads((tmp_path / "analysis.json").read_text())["ahat"] == list(AHAT_60S)
    assert (tmp_path / "analysis.txt").read_text().startswith("Linearization")
    assert a.ahat == AHAT_60S


def test_filters_figure_marks_the_time_scales(paper, frozen):
    fig = filters_figure(frozen, paper, factors=(0.1, 1.0, 10.0))
    ax = fig.axes[0]
    xs = sorted(float(line.get_xdata()[0]) for line in ax.lines if len(line.get_xdata()) == 2
                and line.get_xdata()[0] == line.get_xdata()[1])
    want = sorted([2.5 / 0.048, frozen.bandwidth["speed"], frozen.bandwidth["turn"],
                   frozen.natural_frequency.max()])
    np.testing.assert_allclose(xs, want, rtol=1e-12)
    assert len([ln for ln in ax.lines if len(ln.get_xdata()) > 2]) == 3   # three filter curves


def test_invalid_requests(paper):
    with pytest.raises(ValueError, match="DSC"):
        error_dynamics(paper.with_controller(kind="backstepping"))
    with pytest.raises(ValueError, match="ahat"):
        error_dynamics(paper, ahat=(1.0, 2.0))
    with pytest.raises(ValueError, match="ahat"):
        error_dynamics(paper, ahat="frozen")
    with pytest.raises(EquilibriumError, match="σ-modification"):
        find_equilibrium(error_dynamics(paper.with_controller(adaptation="projection")),
                         paper.with_controller(adaptation="projection"), v_r=V_R)
    with pytest.raises(EquilibriumError, match="v_r = 0"):
        find_equilibrium(error_dynamics(paper), paper, v_r=0.0)


def test_world_frame_jacobian_adds_three_zero_poles(paper, states):
    """The 18-state world-frame Jacobian: the error poles plus three zeros (SE(2) invariance)."""
    import casadi as ca
    import mpmath

    ed = error_dynamics(paper)
    X = np.asarray(ed.lift(states.equilibrium)).ravel()
    f = closed_loop_function(straight_line(V_R), paper.controller)
    Xs = ca.SX.sym("X", 18)
    jac = ca.Function("J", [Xs], [ca.jacobian(f(0, Xs, parameter_vector(paper),
                                                ca.DM.zeros(2))[0], Xs)])
    J = np.asarray(jac(X))
    with mpmath.workdps(50):
        ev = np.array([complex(v) for v in mpmath.eig(mpmath.matrix(J.tolist()), left=False,
                                                       right=False)])
    small = np.abs(ev) < 1e-20
    assert small.sum() == 3
    rest = ev[~small]
    for p in states.poles:
        assert np.min(np.abs(rest - p)) <= 1e-9 * abs(p)
