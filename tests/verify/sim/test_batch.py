"""Tests of dsclab.verify.sim.batch: the batched runner and the compiled gradient chunks.

The gradient chunks are checked on one chunk (1 s of the paper scenario, with its
disturbance): the checkpointing forward chunk against the batch runner's own run, and
the reverse chunk against central differences of that run, step h = 1e-4·|q_c|
(truncation ~1e-8 relative on this horizon; round-off of 1000 steps ~1e-10): the
tolerance on the derivatives is rtol 1e-5 of the largest one.  The reverse chunk is
also fed the checkpoints in forward order, which must give a different (wrong) answer:
the comparison can fail.
"""

import dataclasses
import numpy as np
import pytest
from dsclab.design.functions import N_P, N_X, X_LAYOUT
from dsclab.design.scenario import Scenario
from dsclab.verify.sim.batch import (
    GRADIENT_SLOTS,
    BatchRunner,
    checkpoint_bytes,
    chunk_size,
    compiled_gradient,
)
from dsclab.verify.sim.metrics import _A, MetricOptions

RTOL = 1e-5
#: gains (k1, k2, k5, γ1) and physical parameters (r, m_c) probed by central differences
COLUMNS = (22, 23, 26, 31, 1, 2)


@pytest.fixture(scope="module")
def one_chunk():
    s = Scenario.load("paper").with_simulation(duration=1.0)
    runner = BatchRunner.for_scenario(s)
    assert runner.n_steps == runner.chunk == 1000
    grad = compiled_gradient(s.reference, s.controller, runner.chunk)
    # rms window from t0 = 0.5 s: the sums of S² see half the chunk
    return s, runner, grad, runner.inputs(s, MetricOptions(t0=0.5))


def test_chunk_size_tiles_the_run():
    assert chunk_size(60000) == 1000
    assert chunk_size(1001) == 143 and 1001 % 143 == 0
    assert chunk_size(7) == 7


def test_runner_takes_auto_and_refuses_other_integrators():
    s = Scenario.load("paper").with_simulation(duration=1.0)
    assert BatchRunner.for_scenario(s.with_simulation(integrator="auto")).n_steps == 1000
    for bad in (s.with_simulation(integrator="cvodes"),
                s.with_simulation(discretization="euler")):
        with pytest.raises(ValueError, match="fixed-step RK4"):
            BatchRunner.for_scenario(bad)


def test_forward_chunk_is_the_runner_plus_checkpoints(one_chunk):
    _, runner, grad, (X0, a0, q, E, mp) = one_chunk
    X_end, a_end, Xs = (np.asarray(v) for v in grad.forward(X0, a0, q, E, mp))
    want_X, want_a = (np.asarray(v).ravel() for v in runner.run(X0, a0, q, E, mp))
    # same SX step, same compiler flags: equal up to the order of floating-point operations
    np.testing.assert_allclose(X_end.ravel(), want_X, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(a_end.ravel(), want_a, rtol=1e-12, atol=1e-14)
    assert Xs.shape == (N_X, 1000)
    np.testing.assert_array_equal(Xs[:, 0], X0)  # column k is the state *before* step k
    assert not np.allclose(Xs[:, -1], X_end.ravel())


def _reverse(grad, q, E, mp, Xs, *, lam, C, reverse_order=True):
    """∂(seeded outputs)/∂q of one chunk: one reverse chunk of one direction."""
    # the chunk reverses its columns itself: handing it reversed ones is the wrong order
    Xc, Ec = (Xs, E) if reverse_order else (Xs[:, ::-1], E[:, ::-1])
    W = np.concatenate([lam, np.zeros(N_P + 1)])
    out = np.asarray(grad.reverse[1](W, np.ascontiguousarray(Xc), q, np.ascontiguousarray(Ec),
                                     mp, C.reshape(-1, 1))).ravel()
    return out[N_X:]


def _central(runner, X0, a0, q, E, mp, pick, columns, rel=1e-4):
    out = []
    for c in columns:
        h = rel * abs(q[c])
        vals = []
        for sign in (1.0, -1.0):
            qq = q.copy()
            qq[c] += sign * h
            X_end, a_end = (np.asarray(v).ravel() for v in runner.run(X0, a0, qq, E, mp))
            vals.append(pick(X_end, a_end))
        out.append((vals[0] - vals[1]) / (2 * h))
    return np.array(out)


@pytest.mark.parametrize("target", ["s2_S11", "energy", "ahat1"])
def test_reverse_chunk_agrees_with_central_differences(one_chunk, target):
    _, runner, grad, (X0, a0, q, E, mp) = one_chunk
    Xs = np.asarray(grad.forward(X0, a0, q, E, mp)[2])
    lam, C = np.zeros(N_X), np.zeros(len(GRADIENT_SLOTS))
    if target == "ahat1":      # the final estimate is a state: its seed goes on λ_X
        lam[X_LAYOUT["ahat"].start] = 1.0
        pick = lambda X, a: X[X_LAYOUT["ahat"].start]
    else:                      # a sum of the accumulator: its adjoint is the constant C
        slot = _A["s2"].start if target == "s2_S11" else _A["energy"].start
        C[GRADIENT_SLOTS.index(slot)] = 1.0
        pick = lambda X, a: a[slot]
    g = _reverse(grad, q, E, mp, Xs, lam=lam, C=C)[list(COLUMNS)]
    fd = _central(runner, X0, a0, q, E, mp, pick, COLUMNS)
    scale = np.max(np.abs(fd))
    assert scale > 0 and np.sum(np.abs(fd) > 1e-3 * scale) >= 3
    np.testing.assert_allclose(g, fd, rtol=0, atol=RTOL * scale)
    # the checkpoints in forward order are the wrong states: the check can fail
    wrong = _reverse(grad, q, E, mp, Xs, lam=lam, C=C, reverse_order=False)[list(COLUMNS)]
    assert np.max(np.abs(wrong - fd)) > 1e3 * RTOL * scale


def test_checkpoint_bytes_counts_the_states_before_every_step(one_chunk):
    _, _, grad, (X0, a0, q, E, mp) = one_chunk
    Xs = np.asarray(grad.forward(X0, a0, q, E, mp)[2])
    assert checkpoint_bytes(1000) == Xs.nbytes == 18 * 8 * 1000
    assert checkpoint_bytes(60000) == 60 * checkpoint_bytes(1000)


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(
        (np.isnan(a[k]) and np.isnan(b[k])) or a[k] == b[k] for k in a)


def test_evaluate_drops_diverged_runs_after_their_segment(monkeypatch):
    """γ3 = 10 diverges within the first steps: later segments run without it, same results."""
    from dsclab.verify.sim import batch
    s = Scenario.paper().with_simulation(duration=20.0)
    runner = BatchRunner.for_scenario(s)
    assert runner.segment is not None and runner.n_steps % runner.segment_steps == 0
    assert runner.n_steps // runner.segment_steps == 4        # 5 s segments over 20 s
    bad = s.replace(gains=s.gains.replace(gamma3=10.0))
    other = s.replace(gains=s.gains.replace(k2=5.0)).with_noise(True, seed=3)
    alone = [runner.evaluate([x])[0] for x in (s, bad, other)]   # one run: the whole-run path
    sizes = []
    real = batch._mapped

    def spy(run, n, workers):
        sizes.append((run.name(), n))
        return real(run, n, workers)
    monkeypatch.setattr(batch, "_mapped", spy)
    rows = runner.evaluate([s, bad, other], workers=2)
    assert sizes == [("segment", 3)] + [("segment", 2)] * 3    # the wild run left after 5 s
    assert rows[1]["diverged"] == 1.0 and rows[0]["diverged"] == rows[2]["diverged"] == 0.0
    for got, want in zip(rows, alone):
        assert _same(got, want), (got, want)


def test_no_segments_when_the_chunks_do_not_tile_into_them():
    s = Scenario.paper().with_simulation(duration=2.0)          # under one segment
    assert BatchRunner.for_scenario(s).segment is None
    s = Scenario.paper()
    s = s.replace(reference=dataclasses.replace(s.reference, hold_last=True)).with_simulation(
        duration=61.0)                                          # 61 chunks: only 1 s pieces
    assert BatchRunner.for_scenario(s).segment is None
