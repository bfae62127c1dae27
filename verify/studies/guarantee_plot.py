"""The figure of ``dsclab guarantee``: V(t) against the levels, V̇(t) against the bound of (39).

Examples
--------
>>> callable(plot_guarantee)
True
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...design.usertext import mpl_literal

__all__ = ["plot_guarantee"]


def plot_guarantee(g, path) -> Path:
    """Two panels: V(t) with μ, μ* and the ultimate level (log scale); V̇(t) and
    −2ζ(V − V_p) + ε (symmetric log scale)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    s = g.series
    if not s:
        fig, ax = plt.subplots(figsize=(8, 2))
        ax.axis("off")
        ax.text(0.5, 0.5, mpl_literal(g.run_constants.get("note", "no run"), max_len=200),
                ha="center", va="center", wrap=True, fontsize=9)
        path = Path(path)
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return path
    t = s["t"]
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    a.semilogy(t, np.maximum(s["V"], 1e-300), label="V(t) along the run")
    levels = [("μ (reported level)", g.level.mu, "C1"), ("μ*", g.theorem1.mu_star, "C3")]
    if g.ultimate:
        levels.append(("ultimate level", g.ultimate["level"], "C2"))
    for name, v, c in levels:
        if v is not None and math.isfinite(v) and v > 0:
            a.axhline(v, color=c, ls="--", lw=1, label=f"{name} = {v:.3g}")
    a.set_ylabel("V")
    a.legend(fontsize=8, loc="best")
    a.set_title(mpl_literal(f"Theorem 1 against the run: {g.scenario}"))
    b.plot(t, s["Vdot"], lw=0.8, label="V̇(t) (chain rule along the run)")
    b.plot(t, s["bound"], lw=1.0, label="−2ζ(V − V_p) + ε")
    b.set_yscale("symlog", linthresh=max(1e-3, abs(g.run_constants["epsilon"])))
    if g.run is not None and math.isfinite(g.run.t_worst):
        b.axvline(g.run.t_worst, color="k", lw=0.6, ls=":",
                  label=f"worst margin {g.run.worst:.3g} at t = {g.run.t_worst:.3g} s")
    b.set_xlabel("t [s]")
    b.set_ylabel("V̇")
    b.legend(fontsize=8, loc="best")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
