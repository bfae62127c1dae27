"""Every symbol of the paper, in one place.

Physical parameters and gains are positive SymPy symbols (no number is baked
into any expression of :mod:`dsclab.symbolic`); states and signals are real
symbols.  The tuples at the bottom fix the *order* of every vector that the
numeric layers (:mod:`dsclab.design`, :mod:`dsclab.verify`) pass around, so
the calling convention is written down exactly once.

Examples
--------
>>> from dsclab.symbolic import symbols as s
>>> s.r.is_positive, s.x13.is_real
(True, True)
>>> [p.name for p in s.GAINS][:3]
['k1', 'k2', 'k3']
"""

from __future__ import annotations

import sympy as sp

__all__ = [
    "PHYSICAL", "GAINS", "X1", "X2", "X3", "XC", "REF", "XR", "ZR", "U", "TAU_D", "REF_HI",
    "ADAPTATION",
    "t",
]


def _pos(names: str):
    return sp.symbols(names, positive=True)


def _real(names: str):
    return sp.symbols(names, real=True)


# --- physical parameters, (2)-(5) ------------------------------------------
R, d, r = _pos("R d r")                       # half width, CoM offset, wheel radius
m_c, m_w = _pos("m_c m_w")                    # body mass, wheel+motor mass
I_c, I_w, I_m = _pos("I_c I_w I_m")           # inertias (body, wheel axis, wheel diameter)
d11, d22 = _pos("d_11 d_22")                  # damping
r_a1, r_a2 = _pos("r_a1 r_a2")                # armature resistance
l_a1, l_a2 = _pos("l_a1 l_a2")                # armature inductance
k_e1, k_e2 = _pos("k_e1 k_e2")                # back-EMF constants
k_t1, k_t2 = _pos("k_t1 k_t2")                # torque constants
n1, n2 = _pos("n_1 n_2")                      # gear ratios
d_m1, d_m2 = _pos("d_m1 d_m2")                # disturbance bounds, Assumption 1

# --- gains, Section III ----------------------------------------------------
k1, k2, k3, k4, k5 = _pos("k1 k2 k3 k4 k5")
gamma1, gamma2, gamma3, gamma4 = _pos("gamma1 gamma2 gamma3 gamma4")
sigma1, sigma2, sigma3, sigma4 = _pos("sigma1 sigma2 sigma3 sigma4")
tau2, tau3 = _pos("tau2 tau3")
delta1, delta2 = _pos("delta1 delta2")

# --- abstract entries of M, (2): for checks that hold for every symmetric M --
m11, m12 = sp.Symbol("m11", positive=True), sp.Symbol("m12", real=True)

# --- Remark 6: e-modification and projection constants ----------------------
nu1, nu2, nu3, nu4 = _pos("nu1 nu2 nu3 nu4")
ahat_max1, ahat_max2, ahat_max3, ahat_max4 = _pos("ahat_max1 ahat_max2 ahat_max3 ahat_max4")

# --- states (6)-(8) --------------------------------------------------------
x11, x12, x13 = _real("x11 x12 x13")          # q = (x, y, theta)
x21, x22 = _real("x21 x22")                   # z = (v1, v2), wheel angular velocities
x31, x32 = _real("x31 x32")                   # i_a, armature currents
u1, u2 = _real("u1 u2")                       # motor voltages
tau_d1, tau_d2 = _real("tau_d1 tau_d2")       # disturbance torques

# --- controller state: filters (16), (23) and estimates (15), (22), (27) ----
x2f1, x2f2 = _real("x2f1 x2f2")
x3f1, x3f2 = _real("x3f1 x3f2")
ahat1, ahat2, ahat3, ahat4 = _real("ahat1 ahat2 ahat3 ahat4")

# --- reference robot (9) ---------------------------------------------------
x_r, y_r, theta_r = _real("x_r y_r theta_r")
v_r = sp.Symbol("v_r", positive=True)         # Assumption 3: v_r > 0
omega_r, vdot_r = _real("omega_r vdot_r")
omegadot_r, vddot_r = _real("omegadot_r vddot_r")   # derivatives the stability analysis needs
omegaddot_r, vdddot_r = _real("omegaddot_r vdddot_r")  # and backstepping's second derivatives
t = sp.Symbol("t", real=True)

# --- ordered vectors: the calling convention -------------------------------
PHYSICAL = (R, d, r, m_c, m_w, I_c, I_w, I_m, d11, d22,
            r_a1, r_a2, l_a1, l_a2, k_e1, k_e2, k_t1, k_t2, n1, n2, d_m1, d_m2)
GAINS = (k1, k2, k3, k4, k5, gamma1, gamma2, gamma3, gamma4,
         sigma1, sigma2, sigma3, sigma4, tau2, tau3, delta1, delta2)
X1 = (x11, x12, x13)
X2 = (x21, x22)
X3 = (x31, x32)
U = (u1, u2)
TAU_D = (tau_d1, tau_d2)
XC = (x2f1, x2f2, x3f1, x3f2, ahat1, ahat2, ahat3, ahat4)
XR = (x_r, y_r, theta_r)
ZR = (v_r, omega_r, vdot_r)
REF = XR + ZR
#: Reference derivatives backstepping needs beyond ``REF``: (ω̇_r, v̈_r, ω̈_r, v⃛_r).
REF_HI = (omegadot_r, vddot_r, omegaddot_r, vdddot_r)
#: Constants of the e-modification (ν) and the projection (â_max), Remark 6.
ADAPTATION = (nu1, nu2, nu3, nu4, ahat_max1, ahat_max2, ahat_max3, ahat_max4)
