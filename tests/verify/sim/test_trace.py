"""Trace: save/load round trip, summary, sampling."""

import numpy as np
from dsclab.verify.sim.trace import SIGNALS, Trace


def _trace(rng, n=50):
    tr = Trace.empty(n)
    tr.t[:] = np.linspace(0, 30, n)
    for k in SIGNALS:
        getattr(tr, k)[:] = rng.normal(size=getattr(tr, k).shape)
    tr.meta.update(scenario="x", dt=0.1)
    return tr


def test_round_trip(tmp_path, rng):
    tr = _trace(rng)
    back = Trace.load(tr.save(tmp_path / "t.npz"))
    assert back == tr and back.meta == tr.meta


def test_summary_uses_samples_after_settling(rng):
    tr = _trace(rng)
    tr.S1[0, tr.t < 20] = 100.0
    s = tr.summary(t_settle=20.0)
    assert s["S11"]["max_abs"] < 100.0
    assert s["S11"]["rms"] == np.sqrt(np.mean(tr.S1[0, tr.t >= 20] ** 2))
    assert tr.summary(t_settle=0.0)["S11"]["max_abs"] == 100.0


def test_truncate_and_sample(rng):
    tr = _trace(rng)
    short = tr.truncate(10)
    assert short.n == 10 and short.u.shape == (2, 10)
    mid = tr.sample([(tr.t[3] + tr.t[4]) / 2])["u"][:, 0]
    np.testing.assert_allclose(mid, (tr.u[:, 3] + tr.u[:, 4]) / 2, rtol=1e-14, atol=1e-14)


def test_summary_carries_the_figure_time_offset(rng):
    tr = _trace(rng)
    assert "figure_time_offset" not in tr.summary()
    tr.meta["figure_time_offset"] = 0.0125
    assert tr.summary()["figure_time_offset"] == 0.0125
