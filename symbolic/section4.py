"""Section IV's printed numbers: the operating range where checks place counterexamples first.

The paper's simulation (Section IV) fixes the physical parameters, the gains and a
reference whose speed v_r stays in [0, 0.5] m/s.  A check that refutes a claim
prefers a counterexample inside this range and says when none exists there.  These
are the numbers of the shipped ``paper`` scenario (``design/scenarios/paper.toml``;
a test keeps the two equal); ``symbolic/`` cannot read the scenario, so they are
stated here once, by symbol name.

Examples
--------
>>> SECTION4_PHYSICAL["r"], SECTION4_GAINS["k1"], SECTION4_VR_MAX
(0.15, 3.0, 0.5)
"""

from __future__ import annotations

__all__ = ["SECTION4_PHYSICAL", "SECTION4_GAINS", "SECTION4_VR_MAX"]

#: Section IV's physical parameters as printed, by symbol name (K_T as the paper's number,
#: see check section4-kt).
SECTION4_PHYSICAL = {"R": 0.75, "d": 0.3, "r": 0.15, "m_c": 30.0, "m_w": 1.0, "I_c": 15.625,
                     "I_w": 0.005, "I_m": 0.0025, "d_11": 5.0, "d_22": 5.0, "r_a1": 2.5,
                     "r_a2": 2.5, "l_a1": 0.048, "l_a2": 0.048, "k_e1": 0.02, "k_e2": 0.02,
                     "k_t1": 0.2613, "k_t2": 0.2613, "n_1": 62.55, "n_2": 62.55,
                     "d_m1": 0.5, "d_m2": 0.5}
#: Section IV's gains, by symbol name (δ1, δ2 are not printed).
SECTION4_GAINS = {"k1": 3.0, "k2": 3.0, "k3": 2.0, "k4": 2.0, "k5": 2.0, "gamma1": 5.0,
                  "gamma2": 5.0, "gamma3": 1e-5, "gamma4": 1e-10, "tau2": 0.01, "tau3": 0.01,
                  **{f"sigma{j}": 0.001 for j in range(1, 5)}}
#: The largest reference speed of Section IV, m/s (reached at t = 22.5 s).
SECTION4_VR_MAX = 0.5
