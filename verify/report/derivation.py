# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # The adaptive DSC controller of Park, Yoo, Park & Choi (2010), derived and machine-checked
#
# B. S. Park, S. J. Yoo, J. B. Park and Y. H. Choi, *A Simple Adaptive Control Approach for
# Trajectory Tracking of Electrically Driven Nonholonomic Mobile Robots*, IEEE Trans. Control
# Systems Technology, 2010. The paper's model, design steps and stability proof, in its order,
# each derived with dsclab and checked by `dsclab check`; then its Section IV simulations.

# %% [markdown]
# ## How to read this report
#
# Each step of the paper has three parts. First comes the paper's statement, with its equation
# number. Then a code cell derives it with dsclab's own functions and shows the derived
# expression. Last comes the verdict of each check of `dsclab check` on that claim, with its
# evidence: a condition, a counterexample, a correction or a certificate. The verdicts:
#
# - **holds**: proved symbolically (an identity reduced to 0, or an inequality whose slack is
#   a sum of manifestly non-negative terms);
# - **holds if**: true only under the condition shown;
# - **refuted**: false, with a counterexample of plain numbers;
# - **numeric only**: no symbolic proof; supported by seeded random trials;
# - **misprint**: the printed statement differs from the derivation; the correction is shown.
#
# Every physical parameter is a positive symbol; no number enters a check unless the check
# says so. The notebook's source is `verify/report/derivation.py` in dsclab (a jupytext
# script); `dsclab report` runs it on a fresh kernel with the scenario as a parameter.

# %% tags=["parameters"]
SCENARIO = "paper"
STUDY_DIR = None  # a directory holding the outputs of `dsclab paper`, whose figures are shown
CHECK_RECORDS = None  # a JSON file of check results already computed (by `dsclab paper`)
TRACES = None  # {"dsc": file, "backstepping": file}: runs of this scenario already simulated

# %%
import sympy as sp
from dsclab.design import Scenario
from dsclab.design.usertext import md_text
from dsclab.symbolic import signals as sg
from dsclab.symbolic import symbols as sy
from dsclab.verify.report.notebook import (
    CheckLog,
    Note,
    Picture,
    Text,
    comparison_note,
    display,
    feature,
    show,
    tracking_table,
)
from dsclab.verify.report.study_figures import StudyOutputs

scenario = Scenario.load(SCENARIO)
checks = CheckLog(precomputed=CHECK_RECORDS)
outputs = StudyOutputs(STUDY_DIR, scenario=scenario.name)
display(Note(f"Scenario for Section IV: **{md_text(scenario.name)}** — {md_text(scenario.description)}"))

# %% [markdown]
# ## II. Problem statement: the model (1)–(9)
#
# ### (1)–(2) Kinematics and dynamics of the robot
#
# $$\dot{q} = J(q)z = 0.5r \begin{bmatrix} \cos \theta & \cos \theta \\ \sin \theta & \sin \theta \\ R^{-1} & -R^{-1} \end{bmatrix} \begin{bmatrix} v_1 \\ v_2 \end{bmatrix} \tag{1}$$
#
# $$\tau = M\dot{z} + C(\dot{q})z + Dz + \tau_d \tag{2}$$
#
# with $q = [x, y, \theta]^T$, $z = [v_1, v_2]^T$ the angular velocities of the right and left
# wheels, $M = \begin{bmatrix} m_{11} & m_{12} \\ m_{12} & m_{11} \end{bmatrix}$,
# $C(\dot{q}) = 0.5R^{-1}r^2 m_c d \begin{bmatrix} 0 & \dot{\theta} \\ -\dot{\theta} & 0 \end{bmatrix}$,
# $D = \mathrm{diag}[d_{11}, d_{22}]$, $m_{11} = 0.25R^{-2}r^2(mR^2 + I) + I_w$,
# $m_{12} = 0.25R^{-2}r^2(mR^2 - I)$, $m = m_c + 2m_w$, $I = m_c d^2 + 2m_w R^2 + I_c + 2I_m$.
#
# dsclab writes $J$, $M$ and $C$ once (`eq1_J`, `eq2_M`, `eq2_C`), and rederives $M$ from the
# Lagrangian of the body and the two wheels with the no-side-slip and rolling constraints
# (`lagrange_M`).

# %%
from dsclab.symbolic.dynamics import eq2_C, eq2_M, eq2_m11, eq2_m12
from dsclab.symbolic.kinematics import eq1_J
from dsclab.symbolic.lagrangian import lagrange_M

show("J(q)", eq1_J())
show("m_{11}", eq2_m11())
show("m_{12}", eq2_m12())
show(r"C(\dot{q})", eq2_C(sp.Symbol("thetadot")))
show(r"M_{\mathrm{Lagrange}} - M", sp.simplify(lagrange_M() - eq2_M()))

# %% [markdown]
# **Property.** The inertia matrix $M$ is symmetric and positive definite.
#
# **Assumption 1.** The disturbances are bounded so that $|\tau_{di}| \leq d_{mi}$, $i = 1, 2$.

# %%
checks.run("eq2-lagrange", "property-M", "assumption1")

# %% [markdown]
# ### (3)–(5) The DC motors
#
# $$\left\{ \begin{array}{l} \tau_m = K_T i_a \\ u = R_a i_a + L_a \dot{i}_a + K_E \dot{\theta}_m \end{array} \right. \tag{3}$$
#
# $$n_j = \frac{\dot{\theta}_{mj}}{v_j} = \frac{\tau_j}{\tau_{mj}} \tag{4}$$
#
# $$\left\{ \begin{array}{l} \tau = N K_T i_a \\ u = R_a i_a + L_a \dot{i}_a + N K_E z \end{array} \right. \tag{5}$$
#
# with $K_T = \mathrm{diag}[k_{t1}, k_{t2}]$, $R_a$, $L_a$, $K_E$ diagonal and
# $N = \mathrm{diag}[n_1, n_2]$.
#
# **Assumption 2.** All parameters of (1), (2) and (5) are constant but unknown, and lie in a
# compact set.

# %%
from dsclab.symbolic.actuator import N, eq3_motor, eq4_gear

tau_m, u_motor = eq3_motor()
show(r"\tau = N \tau_m", N() * tau_m)
show("u", u_motor.subs(eq4_gear()))
checks.run("eq5")

# %% [markdown]
# ### (6)–(8) State-space form
#
# With $x_1 = q$, $x_2 = z$, $x_3 = i_a$:
#
# $$\dot{x}_1 = J(x_1)x_2 \tag{6}$$
#
# $$\dot{x}_2 = M^{-1}(-C(\dot{x}_1)x_2 - Dx_2 - \tau_d + NK_T x_3) \tag{7}$$
#
# $$\dot{x}_3 = L_a^{-1}(u - R_a x_3 - NK_E x_2) \tag{8}$$
#
# (6) is derived from the wheel constraints (no side slip, pure rolling), (7) by solving (2)
# for $\dot{z}$ (here with $M$'s entries kept as the symbols $m_{11}$, $m_{12}$), (8) by
# solving (5) for $\dot{i}_a$.

# %%
from dsclab.symbolic.actuator import eq8_actuator
from dsclab.symbolic.dynamics import eq7_dynamics
from dsclab.symbolic.kinematics import rolling_kinematics

show(r"\dot{x}_1", rolling_kinematics())
show(r"\dot{x}_2", eq7_dynamics(m11=sy.m11, m12=sy.m12))
show(r"\dot{x}_3", eq8_actuator())
checks.run("eq6", "eq7", "eq8")

# %% [markdown]
# ### (9) The reference robot
#
# $$\left\{ \begin{array}{l} \dot{x}_r = v_r \cos \theta_r \\ \dot{y}_r = v_r \sin \theta_r \\ \dot{\theta}_r = \omega_r \end{array} \right. \tag{9}$$
#
# **Assumption 3.** The reference signal $z_r = [v_r, \omega_r]^T$ is bounded, and $v_r > 0$.
# (Remark 1: the case $v_r = 0$ is not considered.)

# %%
from dsclab.symbolic.reference import eq9_reference

show(r"\dot{x}_r, \dot{y}_r, \dot{\theta}_r", eq9_reference())
checks.run("assumption3")

# %% [markdown]
# ## III-A. Step 1: the kinematics, (10)–(16)
#
# ### (10)–(11) The first error surface and its derivative
#
# $$\begin{bmatrix} S_{11} \\ S_{12} \\ \bar{S}_{13} \end{bmatrix} = \begin{bmatrix} \cos x_{13} & \sin x_{13} & 0 \\ -\sin x_{13} & \cos x_{13} & 0 \\ 0 & 0 & 1 \end{bmatrix} \begin{bmatrix} x_r - x_{11} \\ y_r - x_{12} \\ \theta_r - x_{13} \end{bmatrix} \tag{10}$$
#
# $$\begin{array}{rl} \dot{S}_{11} & = \frac{r}{2R}(x_{21} - x_{22})S_{12} - \frac{r}{2}(x_{21} + x_{22}) + v_r \cos \bar{S}_{13} \\ \dot{S}_{12} & = -\frac{r}{2R}(x_{21} - x_{22})S_{11} + v_r \sin \bar{S}_{13} \\ \dot{\bar{S}}_{13} & = \omega_r - \frac{r}{2R}(x_{21} - x_{22}) \end{array} \tag{11}$$
#
# The derivation: differentiate (10) by the chain rule along (6) and (9), then write
# $x_r, y_r, \theta_r$ through $S_{11}, S_{12}, \bar{S}_{13}$ (the inverse of (10)).

# %%
from dsclab.symbolic.boundary_layer import total_derivative
from dsclab.symbolic.error_surfaces import eq10_error_surface, eq11_error_dynamics
from dsclab.symbolic.kinematics import eq6_kinematics

S1 = eq10_error_surface()
rates = dict(zip(sy.X1, eq6_kinematics())) | dict(zip(sy.XR, eq9_reference()))
c, s = sp.cos(sy.x13), sp.sin(sy.x13)
inverse_of_10 = {sy.x_r: sy.x11 + c * sg.S11 - s * sg.S12,
                 sy.y_r: sy.x12 + s * sg.S11 + c * sg.S12, sy.theta_r: sy.x13 + sg.Sb13}
S1_dot = sp.simplify(total_derivative(S1, rates).subs(inverse_of_10))
show(r"[S_{11}, S_{12}, \bar{S}_{13}]^T", S1)
show(r"\frac{d}{dt}[S_{11}, S_{12}, \bar{S}_{13}]^T", S1_dot)
show(r"\frac{d}{dt}(10) - (11)", sp.simplify(S1_dot - eq11_error_dynamics()))
checks.run("eq11")

# %% [markdown]
# ### (12)–(13) The heading error $S_{13}$
#
# $$S_{13} = \bar{S}_{13} + \arctan(k_1 S_{12} v_r) \tag{12}$$
#
# $$\dot{S}_{13} = \omega_r - \frac{r(x_{21} - x_{22})}{2R} \left(1 + \frac{k_1 v_r S_{11}}{1 + (k_1 S_{12} v_r)^2} \right) + \alpha_1 \tag{13}$$
#
# where $\alpha_1 = (k_1 v_r^2 \sin(\bar{S}_{13}) + k_1 S_{12} \dot{v}_r) / (1 + (k_1 S_{12} v_r)^2)$.

# %%
from dsclab.symbolic.error_surfaces import eq12_S13, eq13_alpha1, eq13_S13_dot

dyn = eq11_error_dynamics()
S13_dot = total_derivative(eq12_S13(), {sg.S11: dyn[0], sg.S12: dyn[1], sg.Sb13: dyn[2],
                                        sy.v_r: sy.vdot_r})
show("S_{13}", eq12_S13())
show(r"\alpha_1", eq13_alpha1())
show(r"\frac{d}{dt}(12) - (13)", sp.cancel(sp.expand(
    S13_dot - eq13_S13_dot().subs(sg.alpha1, eq13_alpha1()))))
checks.run("eq13")

# %% [markdown]
# ### (14)–(15) The virtual control $\bar{x}_2$ and the adaptation of $\hat{a}_1, \hat{a}_2$
#
# $$\bar{x}_2 = [\bar{x}_{21}, \bar{x}_{22}]^T = [h_1 + h_2, h_1 - h_2]^T \tag{14}$$
#
# $$\begin{array}{rl} h_1 & = \hat{a}_1 v_r \cos(\bar{S}_{13}) + k_2 S_{11} + \frac{1}{2}(k_1 v_r)^4 S_{11}^3 \\ h_2 & = \left(1 + \frac{k_1 v_r S_{11}}{1 + (k_1 S_{12} v_r)^2} \right)^{-1} \left(\hat{a}_1 \alpha_2 v_r S_{12} + \hat{a}_2 (\omega_r + \alpha_1) + k_3 S_{13} + \frac{1}{2} S_{13}^3 \right) \\ \alpha_2 & = \int_0^1 \cos(-\arctan(k_1 S_{12} v_r) + \eta S_{13}) d\eta \end{array}$$
#
# in which $a_1 = 1/r$, $a_2 = R/r$; $\hat{a}_i$ is the estimate of $a_i$, updated by
#
# $$\begin{array}{rl} \dot{\hat{a}}_1 & = \gamma_1 (v_r S_{11} \cos(\bar{S}_{13}) + \alpha_2 v_r S_{12} S_{13}) - \sigma_1 \gamma_1 \hat{a}_1 \\ \dot{\hat{a}}_2 & = \gamma_2 (\omega_r + \alpha_1) S_{13} - \sigma_2 \gamma_2 \hat{a}_2 \end{array} \tag{15}$$
#
# with $\hat{a}_1(0) = \hat{a}_2(0) = 0$. dsclab evaluates $\alpha_2$ in closed form (no
# integral, finite at $S_{13} = 0$); the check compares it with the integral.

# %%
from dsclab.symbolic.adaptation import eq15_ahat_dot
from dsclab.symbolic.virtual_control import (
    eq14_alpha2,
    eq14_alpha2_integral,
    eq14_h1,
    eq14_h2,
    eq14_xbar2,
)

show(r"\bar{x}_2", eq14_xbar2())
show("h_1", eq14_h1())
show("h_2", eq14_h2())
show(r"\alpha_2", eq14_alpha2_integral())
show(r"\alpha_2", eq14_alpha2())
show(r"[\dot{\hat{a}}_1, \dot{\hat{a}}_2]^T", eq15_ahat_dot())
checks.run("eq14-alpha2", "eq14-h2")

# %% [markdown]
# ### (16) The first filter
#
# $$\tau_2 \dot{x}_{2f} + x_{2f} = \bar{x}_2, \quad x_{2f}(0) = \bar{x}_2(0) \tag{16}$$

# %%
from dsclab.symbolic.filters import eq16_x2f_dot

show(r"\dot{x}_{2f}", eq16_x2f_dot())

# %% [markdown]
# ## III-A. Step 2: the robot dynamics, (17)–(23)
#
# ### (17)–(20) The second error surface and the regressors
#
# $$S_2 = x_2 - x_{2f} \tag{17}$$
#
# $$\begin{array}{rl} \dot{S}_2 & = \dot{x}_2 - \dot{x}_{2f} \\ & = M^{-1}(-C(\dot{x}_1)x_2 - Dx_2 - \tau_d + NK_T x_3) - \dot{x}_{2f} \\ & \leq M^{-1}NK_T(\Phi_1 W_1 + x_3) \end{array} \tag{18}$$
#
# $$\begin{array}{l} \Phi_1 = \begin{bmatrix} -(x_{21} - x_{22})x_{22} & 0 & -x_{21} & 0 & -\dot{x}_{2f1} & -\dot{x}_{2f2} & 0 & 0 & 1 & 0 \\ 0 & (x_{21} - x_{22})x_{21} & 0 & -x_{22} & 0 & 0 & -\dot{x}_{2f2} & -\dot{x}_{2f1} & 0 & 1 \end{bmatrix} \\ W_1 = \left[\frac{r^3 m_c d}{4R^2 n_1 k_{t1}}, \frac{r^3 m_c d}{4R^2 n_2 k_{t2}}, \frac{d_{11}}{n_1 k_{t1}}, \frac{d_{22}}{n_2 k_{t2}}, \frac{m_{11}}{n_1 k_{t1}}, \frac{m_{12}}{n_1 k_{t1}}, \frac{m_{11}}{n_2 k_{t2}}, \frac{m_{12}}{n_2 k_{t2}}, \frac{d_{m1}}{n_1 k_{t1}}, \frac{d_{m2}}{n_2 k_{t2}} \right]^T \end{array} \tag{19}$$
#
# $$\begin{array}{l} \Phi_2 = \begin{bmatrix} -x_{31} & 0 & -x_{21} & 0 & -\dot{x}_{3f1} & 0 \\ 0 & -x_{32} & 0 & -x_{22} & 0 & -\dot{x}_{3f2} \end{bmatrix} \\ W_2 = [r_{a1}, r_{a2}, n_1 k_{e1}, n_2 k_{e2}, l_{a1}, l_{a2}]^T \end{array} \tag{20}$$
#
# The derivation computes what is left of $(NK_T)^{-1} M \dot{S}_2$ along (7) after
# $\Phi_1 W_1 + x_3$ is taken away; (18) and (19) need it to be zero.

# %%
from dsclab.symbolic.actuator import K_T
from dsclab.symbolic.error_surfaces import eq17_S2
from dsclab.symbolic.regressors import eq19_Phi1, eq19_W1, eq20_Phi2, eq20_W2

S2_dot = eq7_dynamics(m11=sy.m11, m12=sy.m12) - sp.Matrix([sg.x2fdot1, sg.x2fdot2])
M_sym = eq2_M(m11=sy.m11, m12=sy.m12)
W1 = eq19_W1(m11=sy.m11, m12=sy.m12)
remainder = sp.simplify((N() * K_T()).inv() * M_sym * S2_dot - eq19_Phi1() * W1
                        - sp.Matrix(sy.X3))
show("S_2", eq17_S2())
show(r"\Phi_1", eq19_Phi1())
show("W_1^T", W1.T)
show(r"(NK_T)^{-1} M \dot{S}_2 - \Phi_1 W_1 - x_3", remainder)
show(r"\Phi_2", eq20_Phi2())
show("W_2^T", eq20_W2().T)
checks.run("eq18", "eq19", "eq19-bound")

# %% [markdown]
# ### (21)–(23) The virtual control $\bar{x}_3$, the adaptation of $\hat{a}_3$, the second filter
#
# $$\bar{x}_3 = -k_4 S_2 - \frac{\hat{a}_3 \Phi_1 \Phi_1^T S_2}{2\delta_1^2} \tag{21}$$
#
# $$\dot{\hat{a}}_3 = \gamma_3 \frac{S_2^T \Phi_1 \Phi_1^T S_2}{2\delta_1^2} - \sigma_3 \gamma_3 \hat{a}_3 \tag{22}$$
#
# $$\tau_3 \dot{x}_{3f} + x_{3f} = \bar{x}_3, \quad x_{3f}(0) = \bar{x}_3(0) \tag{23}$$
#
# where $\hat{a}_3$ estimates $a_3 = \|W_1\|^2$.

# %%
from dsclab.symbolic.adaptation import eq22_ahat3_dot
from dsclab.symbolic.filters import eq23_x3f_dot
from dsclab.symbolic.virtual_control import eq21_xbar3

show(r"\bar{x}_3", eq21_xbar3())
show(r"\dot{\hat{a}}_3", eq22_ahat3_dot())
show(r"\dot{x}_{3f}", eq23_x3f_dot())

# %% [markdown]
# ## III-A. Step 3: the actuators, (24)–(27)
#
# ### (24)–(25) The third error surface
#
# $$S_3 = x_3 - x_{3f} \tag{24}$$
#
# $$\begin{array}{rl} \dot{S}_3 & = \dot{x}_3 - \dot{x}_{3f} \\ & = L_a^{-1}(u - R_a x_3 - NK_E x_2) - \dot{x}_{3f} \\ & = L_a^{-1}(u + \Phi_2 W_2) \end{array} \tag{25}$$
#
# where $\Phi_2 W_2 = -R_a x_3 - NK_E x_2 - L_a \dot{x}_{3f}$.

# %%
from dsclab.symbolic.actuator import L_a
from dsclab.symbolic.error_surfaces import eq24_S3

S3_dot = eq8_actuator() - sp.Matrix([sg.x3fdot1, sg.x3fdot2])
show("S_3", eq24_S3())
show(r"L_a \dot{S}_3 - (u + \Phi_2 W_2)",
     sp.simplify(L_a() * S3_dot - (sp.Matrix(sy.U) + eq20_Phi2() * eq20_W2())))
checks.run("eq25")

# %% [markdown]
# ### (26)–(27) The control law and the adaptation of $\hat{a}_4$
#
# $$u = -k_5 S_3 - \frac{\hat{a}_4 \Phi_2 \Phi_2^T S_3}{2\delta_2^2} \tag{26}$$
#
# $$\dot{\hat{a}}_4 = \gamma_4 \frac{S_3^T \Phi_2 \Phi_2^T S_3}{2\delta_2^2} - \sigma_4 \gamma_4 \hat{a}_4 \tag{27}$$
#
# where $\hat{a}_4$ estimates $a_4 = \|W_2\|^2$, $\hat{a}_4(0) = 0$.
#
# **Remark 2.** There are 16 unknown parameters in $W_1$ and $W_2$; the controller (14), (21),
# (26) needs only four tuning parameters.
#
# **Remark 3.** The first-order filters avoid the "explosion of complexity" of backstepping:
# $\dot{x}_{2fi} = (\bar{x}_{2i} - x_{2fi})/\tau_2$ and $\dot{x}_{3fi} = (\bar{x}_{3i} - x_{3fi})/\tau_3$
# replace the repeated derivatives of the virtual controls (measured in Section IV below).
#
# In dsclab the whole controller is one ordered chain of definitions, read top to bottom
# like this section; every numeric back end (simulation, C code) is generated from it.

# %%
from dsclab.symbolic.adaptation import eq27_ahat4_dot
from dsclab.symbolic.control_law import eq26_u
from dsclab.symbolic.controller import controller_chain

show("u", eq26_u())
show(r"\dot{\hat{a}}_4", eq27_ahat4_dot())
chain = controller_chain()
display(Text(" → ".join(f"{d.symbol} ({d.eq[2:]})" for d in chain),
             title=f"the controller chain: {len(chain)} definitions, adapted estimates "
                   f"â1..â4 only"))
checks.run("remark2")

# %% [markdown]
# ### The assembled controller against the printed equations
#
# The chain above is what the simulator and the generated C code run. Each assembled
# quantity, with the chain substituted down to the controller's inputs (measurements,
# reference, controller state, gains), is compared with the paper's printed form, typed
# once from the text in `symbolic/printed.py`: $\bar{x}_2$, the laws (15), the filter rates
# (16), (23), $S_2$ (17), $\bar{x}_3$ (21), (22), $S_3$ (24), $u$ (26), (27), and the
# e-modification and projection laws of Remark 6. The CasADi Functions the simulator
# compiles are then evaluated at seeded random points against the SymPy chain
# (`translation`), and the initial filter states the simulator builds are checked against
# (16) and (23): $x_{2f}(0) = \bar{x}_2(0)$, $x_{3f}(0) = \bar{x}_3(0)$, i.e.
# $y_2(0) = y_3(0) = 0$.

# %%
checks.run("eq14-xbar2", "eq15-laws", "eq16-x2f", "eq17-S2", "eq21-xbar3", "eq22-law",
           "eq23-x3f", "eq24-S3", "eq26-u", "eq27-law", "remark6-laws", "translation",
           "eq16-initial", "eq23-initial")

# %% [markdown]
# ## III-B. Stability analysis, (28)–(39)
#
# ### (28)–(32) Boundary-layer errors
#
# $$y_2 = x_{2f} - \bar{x}_2 \tag{28}$$
#
# $$y_3 = x_{3f} - \bar{x}_3 \tag{29}$$
#
# $$\dot{y}_2 = \dot{x}_{2f} - \dot{\bar{x}}_2 = -\frac{y_2}{\tau_2} + \Xi_1(S_1, S_2, y_2, z_r, \hat{a}_1, \hat{a}_2) \tag{30}$$
#
# $$\dot{y}_3 = \dot{x}_{3f} - \dot{\bar{x}}_3 = -\frac{y_3}{\tau_3} + \Xi_2(S_1, S_2, S_3, y_2, y_3, z_r, \hat{a}_3) \tag{31}$$
#
# $$\begin{array}{rl} \Xi_1 & = - \left[\frac{\partial v}{\partial v_r} \dot{v}_r + \frac{\partial v}{\partial S_1} \dot{S}_1 + \frac{\partial v}{\partial \hat{a}_1} \dot{\hat{a}}_1 + \frac{\partial w}{\partial z_r} \dot{z}_r + \frac{\partial w}{\partial S_1} \dot{S}_1 + \frac{\partial w}{\partial \hat{a}_1} \dot{\hat{a}}_1 + \frac{\partial w}{\partial \hat{a}_2} \dot{\hat{a}}_2 \right] \\ \Xi_2 & = k_4 \dot{S}_2 + \frac{1}{2\delta_2^2} \left(\dot{\hat{a}}_3 \Phi_1 \Phi_1^T S_2 + \hat{a}_3 \dot{\Phi}_1 \Phi_1^T S_2 + \hat{a}_3 \Phi_1 \dot{\Phi}_1^T S_2 + \hat{a}_3 \Phi_1 \Phi_1^T \dot{S}_2 \right) \end{array} \tag{32}$$
#
# dsclab computes $\Xi_1 = -d\bar{x}_2/dt$ and $\Xi_2 = -d\bar{x}_3/dt$ by the chain rule along
# the closed loop and compares them with (32) as printed.

# %%
from dsclab.symbolic.boundary_layer import (
    eq28_y2,
    eq29_y3,
    eq30_Xi1,
    eq31_Xi2,
    eq32_Xi1_printed,
)

show("y_2", eq28_y2())
show("y_3", eq29_y3())
Xi1, Xi2 = eq30_Xi1(), eq31_Xi2()
for name, value in (("Ξ1 = −dx̄2/dt", Xi1), ("Ξ2 = −dx̄3/dt", Xi2)):
    display(Text(f"{name}: a {value.shape[0]}-vector of {sp.count_ops(value)} operations in "
                 + ", ".join(sorted(str(v) for v in value.free_symbols))))
display(Text(f"Ξ1 as printed in (32): shape {eq32_Xi1_printed().shape} (a scalar)"))
checks.run("eq30", "eq31", "eq32-Xi1", "eq32-Xi2")

# %% [markdown]
# ### (33)–(35) The Lyapunov function
#
# $$V = V_1 + V_2 \tag{33}$$
#
# $$V_1 = \frac{1}{2r} S_{11}^2 + \frac{1}{2r} S_{12}^2 + \frac{R}{2r} S_{13}^2 + \frac{1}{2\gamma_1} \tilde{a}_1^2 + \frac{1}{2\gamma_2} \tilde{a}_2^2 \tag{34}$$
#
# $$V_2 = \frac{1}{2} \left(S_2^T (M^{-1} NK_T)^{-1} S_2 + S_3^T L_a S_3 + y_2^T y_2 + y_3^T y_3 + \frac{1}{\gamma_3} \tilde{a}_3^2 + \frac{1}{\gamma_4} \tilde{a}_4^2 \right) \tag{35}$$
#
# with the estimation errors $\tilde{a}_j = a_j - \hat{a}_j$, $j = 1, \ldots, 4$.
#
# **Theorem 1.** Under Assumptions 1–3, with the adaptation laws (15), (22), (27), for any
# initial condition with $V(0) \leq \mu$ there are gains $k_1, \ldots, k_5, \tau_2, \tau_3,
# \gamma_j, \sigma_j$ such that all signals of the closed loop are semi-globally uniformly
# ultimately bounded and the tracking errors can be made arbitrarily small.

# %%
from dsclab.symbolic.lyapunov import eq34_V1, eq35_V2

show("V_1", eq34_V1())
show("V_2", eq35_V2())
checks.run("eq35")

# %% [markdown]
# ### (36) The derivative of $V_1$
#
# Noting that $\sin(\bar{S}_{13}) = -\sin(\arctan(k_1 S_{12} v_r)) + S_{13} \alpha_2$, the time
# derivative of (34) along (11)–(15), (17) and (28) is
#
# $$\begin{array}{rl} \dot{V}_1 & = S_{11} \left[-\frac{x_{21} + x_{22}}{2} + a_1 v_r \cos(\bar{S}_{13}) \right] \\ & \quad + S_{13} \left[a_2(\omega_r + \alpha_1) + a_1 v_r \alpha_2 S_{12} - \left(1 + \frac{k_1 v_r S_{11}}{1 + (k_1 S_{12} v_r)^2} \right) \frac{x_{21} - x_{22}}{2} \right] \\ & \quad - \frac{1}{r} S_{12} v_r \sin(\arctan(k_1 S_{12} v_r)) - \frac{\tilde{a}_1 \dot{\hat{a}}_1}{\gamma_1} - \frac{\tilde{a}_2 \dot{\hat{a}}_2}{\gamma_2} \\ & = -k_2 S_{11}^2 - \frac{1}{r} S_{12} v_r \sin(\arctan(k_1 S_{12} v_r)) - k_3 S_{13}^2 - \frac{1}{2} (k_1 v_r)^4 S_{11}^4 - \frac{1}{2} S_{13}^4 \\ & \quad + \sigma_1 \tilde{a}_1 \hat{a}_1 + \sigma_2 \tilde{a}_2 \hat{a}_2 - \frac{S_{21} + S_{22} + y_{21} + y_{22}}{2} S_{11} \\ & \quad - \left(1 + \frac{k_1 v_r S_{11}}{1 + (k_1 S_{12} v_r)^2} \right) \frac{S_{21} - S_{22} + y_{21} - y_{22}}{2} S_{13} \end{array} \tag{36}$$

# %%
from dsclab.symbolic.lyapunov import eq36_V1dot_printed

show(r"\dot{V}_1", eq36_V1dot_printed()[1])
checks.run("eq36-sin", "eq36")

# %% [markdown]
# ### (37)–(38) The derivative of $V_2$
#
# $$\begin{array}{rl} \dot{V}_2 & \leq S_2^T (x_3 + \Phi_1 W_1) + S_3^T (u + \Phi_2 W_2) - y_2^T \left(\frac{y_2}{\tau_2} - \Xi_1 \right) - y_3^T \left(\frac{y_3}{\tau_3} - \Xi_2 \right) \\ & \quad - \frac{1}{\gamma_3} \tilde{a}_3 \dot{\hat{a}}_3 - \frac{1}{\gamma_4} \tilde{a}_4 \dot{\hat{a}}_4 \\ & \leq S_2^T \bar{x}_3 + \frac{(S_2^T \Phi_1 W_1)(S_2^T \Phi_1 W_1)^T}{2\delta_1^2} + \frac{\delta_1^2}{2} + S_3^T u + \frac{(S_3^T \Phi_2 W_2)(S_3^T \Phi_2 W_2)^T}{2\delta_2^2} + \frac{\delta_2^2}{2} \\ & \quad - \frac{1}{\tau_2} \|y_2\|^2 - \frac{1}{\tau_3} \|y_3\|^2 + S_2^T S_3 + S_2^T y_3 + y_2^T \Xi_1 + y_3^T \Xi_2 - \frac{1}{\gamma_3} \tilde{a}_3 \dot{\hat{a}}_3 - \frac{1}{\gamma_4} \tilde{a}_4 \dot{\hat{a}}_4 \\ & \leq S_2^T \bar{x}_3 + \frac{a_3 S_2^T \Phi_1 \Phi_1^T S_2}{2\delta_1^2} + S_3^T u + \frac{a_4 S_3^T \Phi_2 \Phi_2^T S_3}{2\delta_2^2} + \frac{\delta_1^2}{2} + \frac{\delta_2^2}{2} - \frac{1}{\tau_2} \|y_2\|^2 - \frac{1}{\tau_3} \|y_3\|^2 \\ & \quad + S_2^T S_3 + S_2^T y_3 + y_2^T \Xi_1 + y_3^T \Xi_2 - \frac{1}{\gamma_3} \tilde{a}_3 \dot{\hat{a}}_3 - \frac{1}{\gamma_4} \tilde{a}_4 \dot{\hat{a}}_4 \end{array} \tag{37}$$
#
# Substituting (21), (22), (26) and (27) into (37):
#
# $$\begin{array}{rl} \dot{V}_2 & \leq -k_4 \|S_2\|^2 - k_5 \|S_3\|^2 - \frac{1}{\tau_2} \|y_2\|^2 - \frac{1}{\tau_3} \|y_3\|^2 + S_2^T S_3 + S_2^T y_3 + y_2^T \Xi_1 + y_3^T \Xi_2 \\ & \quad + \sigma_3 \tilde{a}_3 \hat{a}_3 + \sigma_4 \tilde{a}_4 \hat{a}_4 + \frac{\delta_1^2}{2} + \frac{\delta_2^2}{2} \end{array} \tag{38}$$

# %%
checks.run("eq37", "eq37-young", "eq37-cs", "eq38")

# %% [markdown]
# ### After (38): do $p_1$, $p_2$ exist?
#
# The proof bounds $\|\Xi_1\| \leq p_1$ on $A_1$ and $\|\Xi_2\| \leq p_2$ on $A_2$ "since
# $A_1$, $A_2$ are compact" and $\Xi_1$, $\Xi_2$ continuous. But $\Xi_1 = -\dot{\bar{x}}_2$
# contains $h_2$, whose denominator vanishes on a surface of $(S_{11}, S_{12})$; the level
# set $\{V \leq \mu\}$ reaches that surface once $\mu$ exceeds a threshold $\mu^*$.

# %%
checks.run("eq38-p1p2")

# %% [markdown]
# ### (39) The bound on $\dot{V}$ and the proof of Theorem 1
#
# Adding (36) and (38) and bounding the cross terms by their absolute values, then (with
# $\|\Xi_1\| \leq p_1$ on the compact set $A_1 \subset \mathbb{R}^9$ and $\|\Xi_2\| \leq p_2$ on
# $A_2 \subset \mathbb{R}^{14}$) by $|k_1 v_r S_{11}/(1 + (k_1 v_r S_{12})^2)| \leq |k_1 v_r S_{11}|$
# and Young's inequality, and choosing $k_2 = 1 + k_2^*$, $k_3 = 1 + k_3^*$,
# $k_4 = 7/4 + k_4^*$, $k_5 = 1/2 + k_5^*$, $1/\tau_2 = 3/4 + p_1^2/(2\delta_3) + \tau_2^*$,
# $1/\tau_3 = 1/2 + p_2^2/(2\delta_4) + \tau_3^*$:
#
# $$\begin{array}{rl} \dot{V} & \leq -k_2^* S_{11}^2 - \frac{1}{r} S_{12} v_r \sin(\arctan(k_1 S_{12} v_r)) - k_3^* S_{13}^2 - k_4^* \|S_2\|^2 - k_5^* \|S_3\|^2 - \sum_{j=1}^4 \frac{1}{2} \sigma_j \tilde{a}_j^2 \\ & \quad - \sum_{i=1}^2 \left\{ \tau_{i+1}^* \|y_{i+1}\|^2 + \left(1 - \frac{\|\Xi_i\|^2}{p_i^2} \right) \frac{p_i^2 \|y_{i+1}\|^2}{2\delta_{i+2}} \right\} + \varepsilon \\ & \leq -2\zeta(V - V_p) + \varepsilon \end{array} \tag{39}$$
#
# with $\varepsilon = (\delta_1^2 + \delta_2^2 + \delta_3 + \delta_4 + \sum_{j=1}^4 \sigma_j a_j^2)/2$,
# $V_p = (1/2r)(S_{12}^2 - S_{12}v_r \sin(\arctan(k_1 S_{12}v_r)))$ and
# $0 < \zeta < \min[rk_2^*, 1, (r/R)k_3^*, M_m k_4^*, (1/L_{a,M})k_5^*, \tau_2^*, \tau_3^*, \sigma_1\gamma_1/2, \ldots, \sigma_4\gamma_4/2]$.
# Since $S_{12}v_r \sin(\arctan(k_1 S_{12}v_r)) \geq 0$, (39) implies $\dot{V} \leq 0$ on
# $V = \mu$ when $\zeta > \varepsilon/2(\mu - V_p)$: $V \leq \mu$ is invariant.

# %%
from dsclab.symbolic.stability import epsilon, zeta_bounds

show(r"\varepsilon", epsilon())
show(r"\zeta", sp.Min(*zeta_bounds(), evaluate=False), relation="<")
checks.run("eq39-abs", "eq39-young", "eq39-gains", "eq39-Vp", "eq39-zeta", "eq39-sets",
           "theorem1")

# %% [markdown]
# ### Theorem 1 for this report's scenario
#
# The theorem needs a level $\mu$ with $V(0) \leq \mu$, $\mu < \mu^*$ (so that $p_1$, $p_2$
# exist) and $\zeta > \varepsilon/2(\mu - V_p)$ on $V = \mu$. With the scenario's numbers
# (`dsclab check --scenario`): $V(0)$ term by term at the initial state the simulator builds,
# $\mu^*$, the largest $\zeta$ and the smallest $\varepsilon$, and whether such a $\mu$ exists.

# %%
from dsclab.verify.studies.theorem1 import theorem1_for_scenario

display(Text(theorem1_for_scenario(scenario).to_table(),
             title=f"Theorem 1 for the scenario {scenario.name!r}"))

# %% [markdown]
# ### Theorem 1 in numbers: what the theorem guarantees, and the bound against the run
#
# `dsclab guarantee` goes further: $p_1$, $p_2$ on $A_1$, $A_2$ by multi-start IPOPT, the
# split of $\delta_3$, $\delta_4$ that maximizes the margin $2\zeta\min(\mu - V_p) - \varepsilon$,
# the ultimate bound when a level works, and $V(t)$, $\dot V(t)$ along the simulated run
# against $\dot V \leq -2\zeta(V - V_p) + \varepsilon$ (from `dsclab paper`, when the report
# is built by it).

# %%
display(*[x for x in (outputs.table("guarantee.txt"), *outputs.figures("theorem1")) if x])

# %% [markdown]
# ### Remarks 4–6
#
# **Remark 4.** $h_2$ in (14) is well defined for all $t \geq 0$: on
# $\Psi(k_1, k_2, k_3) = \{k_1 k_2 k_3 |S_{11}| < 1\}$, with
# $\Omega_1 \subset \Psi(\|k_1\|_\infty, \|k_2\|_\infty, \|k_3\|_\infty) \subset \Omega$ and
# $\Omega = \{V(t) \leq \mu\}$ invariant by (39).
#
# **Remark 5.** (i) Increasing $k_i$ and $\gamma_j$ and decreasing $\tau_2$, $\tau_3$ increase
# $\zeta$ and reduce the error bound $\varepsilon/\zeta$; (ii) decreasing $\sigma_j$ decreases
# $\varepsilon$ and reduces $\varepsilon/\zeta$.
#
# **Remark 6.** An e-modification or a projection can replace the σ-modification of (15),
# (22), (27) (compared over a long run in Section IV below). The checks ask what the
# adaptation part of $\dot{V}$ becomes with each law of the chain, and whether (39) still
# follows.

# %%
checks.run("remark4", "remark5", "remark6-emod", "remark6-projection")

# %% [markdown]
# ## IV. Simulations
#
# ### The parameters of Section IV
#
# $R = 0.75$ m, $d = 0.3$ m, $r = 0.15$ m, $m_c = 30$ kg, $m_w = 1$ kg,
# $I_c = 15.625$ kg·m², $I_w = 0.005$ kg·m², $I_m = 0.0025$ kg·m², $d_{11} = d_{22} = 5$ m;
# $R_a = \mathrm{diag}[2.5, 2.5]$ Ω, $L_a = \mathrm{diag}[0.048, 0.048]$ Ω-s,
# $K_E = \mathrm{diag}[0.02, 0.02]$ V/rad/s, $K_T = \mathrm{diag}[0.2613, 0.2613]$ oz-in/A,
# $N = \mathrm{diag}[62.55, 62.55]$; disturbances Gaussian with mean 0 and variance 0.5,
# $d_{m1} = d_{m2} = 0.5$ N; $k_1 = 3$, $k_2 = 3$, $k_3 = 2$, $k_4 = 2$, $k_5 = 2$,
# $\sigma_i = 0.001$, $\gamma_1 = \gamma_2 = 5$, $\gamma_3 = 10^{-5}$, $\gamma_4 = 10^{-10}$,
# $\tau_2 = \tau_3 = 0.01$.

# %%
if outputs.missing_note():
    display(outputs.missing_note())
display(Text("\n".join(f"  {k} = {v:g}" for k, v in scenario.physical.to_dict().items()),
             title=f"physical parameters of the scenario {scenario.name!r}"),
        Text("\n".join(f"  {k} = {v:g}" for k, v in scenario.gains.to_dict().items()),
             title="gains"))
if scenario.assumptions:
    display(Text("\n".join(f"  - {a}" for a in scenario.assumptions),
                 title="what the paper leaves open, as set in the scenario"))
checks.run("section4-units", "section4-kt")

# %% [markdown]
# ### Fig. 2 and Fig. 3: the simulation next to the digitized paper curves
#
# The closed loop (plant (6)–(8), controller (10)–(27), reference (9)) is generated from the
# symbolic source above, compiled and integrated over the scenario's horizon. Lines are the
# simulation; hollow markers are the curves digitized from the paper's figures.

# %%
from dsclab.verify import DivergenceError, IntegratorError, simulate
from dsclab.verify.report.figures import fig2, fig3
from dsclab.verify.studies.paper_data import compare


def run(s, key):
    """Simulate ``s`` (or load the run ``TRACES[key]`` of it); when it diverges or its
    integrator fails, the good part and the reason."""
    if TRACES and key in TRACES:
        from dsclab.verify.sim.trace import Trace

        return Trace.load(TRACES[key]), None
    try:
        return simulate(s), None
    except (DivergenceError, IntegratorError) as exc:
        return exc.partial, str(exc)


duration = scenario.simulation.duration
paper = Scenario.paper()
if (scenario.physical, scenario.gains, scenario.reference) != (paper.physical, paper.gains,
                                                               paper.reference):
    display(Note("This scenario is not the paper's robot, gains and reference: the markers "
                 "below are the paper's curves, shown for orientation only."))
if duration < paper.simulation.duration:
    display(Note(f"The scenario runs {duration:g} s; the paper's figures show "
                 f"{paper.simulation.duration:g} s, so only the digitized points up to "
                 f"{duration:g} s are compared."))
dsc_scenario = scenario.with_controller(kind="dsc")
trace, dsc_problem = run(dsc_scenario, "dsc")
if dsc_problem:
    display(Note(f"The DSC run stopped: {dsc_problem}"))
have_backstepping = feature("dsclab.symbolic.backstepping")
bs_trace, bs_problem = (run(dsc_scenario.with_controller(kind="backstepping"), "backstepping")
                        if have_backstepping else (None, None))
# the main job's Fig. 2 and Fig. 3 when this directory holds them, else drawn here
display(outputs.figure("fig2.png") or Picture(
            fig2(trace, backstepping=bs_trace),
            alt="Fig. 2: trajectory and tracking errors S11, S12, S13 (DSC solid, "
                "backstepping dash-dot, paper digitized as markers)"),
        outputs.figure("fig3.png") or Picture(
            fig3(trace), alt="Fig. 3: control inputs u1, u2 and estimates â1 to â4 "
                             "(simulation lines, paper digitized as markers)"))
dsc_comparison = compare(trace)
display(Text(dsc_comparison.to_text(), title="simulation − paper, per panel (DSC run)"))
if comparison_note(dsc_comparison, what="the DSC run"):
    display(comparison_note(dsc_comparison, what="the DSC run"))

# %% [markdown]
# ### DSC vs backstepping
#
# The paper compares the tracking errors of the DSC controller with a backstepping
# controller in Fig. 2(b)–(d). dsclab's backstepping is generated from the same chain: the
# filters (16), (23) are dropped and $\dot{x}_{2f}, \dot{x}_{3f}$ become the exact
# derivatives $d\bar{x}_2/dt$, $d\bar{x}_3/dt$ along the nominal model.

# %%
if bs_trace is None:
    display(Note("The backstepping baseline is not part of this dsclab installation, so the "
                 "comparison is left out."))
else:
    if bs_problem:
        display(Note(f"The backstepping run stopped: {bs_problem}"))
    # the paper's comparison is after the transient: the errors from t = 20 s on
    display(tracking_table([("DSC", trace), ("backstepping", bs_trace)], duration=duration))
    bs_comparison = compare(bs_trace, controller="backstepping")
    display(Text(bs_comparison.to_text(),
                 title="backstepping simulation − paper's backstepping curve"))
    if comparison_note(bs_comparison, what="the backstepping run"):
        display(comparison_note(bs_comparison, what="the backstepping run"))

# %% [markdown]
# ### Remark 3 measured: the complexity table
#
# The size of both controllers at each level of the design: count of operations of the
# output written in the controller's inputs (and after common-subexpression elimination),
# CasADi instructions, lines of generated C and the time per call of that C.

# %%
if outputs.has("complexity.png") and outputs.text("complexity.txt") is not None:
    display(outputs.table("complexity.txt"), outputs.figure("complexity.png"))
elif feature("dsclab.verify.studies.complexity") and have_backstepping:
    from dsclab.verify.studies.complexity import complexity

    table = complexity(timing=True, calls=20_000)
    display(Text(table.to_text()),
            Picture(table.plot(), alt="Remark 3: operations, CasADi instructions and time "
                                      "per call of DSC and backstepping, level by level"))
else:
    display(Note("The complexity measurement (Remark 3) is not part of this dsclab "
                 "installation, so its table is left out."))

# %% [markdown]
# ### Remark 6 measured: σ-modification, e-modification and projection
#
# The paper shows 60 s. Over 600 s of the repeated reference, with the disturbance on, the
# three adaptation schemes of Remark 6 keep the estimates bounded differently.

# %%
if outputs.has("adaptation.png") and outputs.text("adaptation.txt") is not None:
    display(outputs.table("adaptation.txt"), outputs.figure("adaptation.png"))
elif feature("dsclab.verify.studies.adaptation"):
    from dsclab.verify.studies.adaptation import adaptation_study

    # its own 600 s of the repeated reference, whatever the scenario's horizon; with the
    # fixed-step RK4, as cvodes would restart at each of the 600 000 holds of the disturbance
    study = adaptation_study(dsc_scenario.with_simulation(integrator="rk4"), duration=600.0)
    display(Text(study.report()),
            Picture(study.figure(), alt="Remark 6: estimates and tracking error over 600 s "
                                        "for sigma-modification, e-modification, projection"))
else:
    display(Note("The adaptation study (Remark 6) is not part of this dsclab installation, "
                 "so it is left out."))

# %% [markdown]
# ### Remark 5 by simulation
#
# Remark 5 says how the gains move the error bound $\varepsilon/\zeta$. `dsclab paper` checks
# it by simulation: each gain swept alone, the tracking error at each value, a verdict per
# part of the remark. When the report is built by `dsclab paper`, its table and figure
# follow (otherwise the note at the start of Section IV names what is not included).

# %%
display(*[x for x in (outputs.table("remark5.txt"), *outputs.figures("remark5")) if x])

# %% [markdown]
# ### The linearization
#
# `dsclab analyze` linearizes the closed loop and reports its poles and how fast the DSC
# filters (16), (23) are against the loop they sit in (from `dsclab paper`, as above).

# %%
display(*[x for x in (outputs.table("analysis.txt"), *outputs.figures("analysis")) if x])

# %% [markdown]
# ### Sensitivity: the gain sweep and the local sensitivities

# %%
import importlib

# the contract for a future dsclab.verify.studies.sensitivity: report_summary(scenario) -> str
sensitivity = (importlib.import_module("dsclab.verify.studies.sensitivity")
               if feature("dsclab.verify.studies.sensitivity") else None)
if outputs.text("sensitivity_local.txt") is not None:
    display(outputs.table("sensitivity_local.txt"))
elif hasattr(sensitivity, "report_summary"):
    display(Text(sensitivity.report_summary(scenario)))
else:
    display(Note("Sensitivity studies (how the results change with the parameters and "
                 "gains) are not part of dsclab yet, so their summary is left out."))

display(*outputs.figures("sweep"), *outputs.figures("sensitivity"))

# %% [markdown]
# ### A tuned design: gains chosen with exact gradients
#
# `dsclab tune` minimizes the rms position error after the transient over the gains, with
# exact gradients through the compiled run, keeping max |u| at most the paper run's own peak.
# It trains on disturbance seeds other than the scenario's, then re-simulates the tuned gains
# on the scenario's own seed and on fresh ones (from `dsclab paper`, a bounded run).

# %%
display(*[x for x in (outputs.table("tune/tune.txt"), *outputs.figures("tune")) if x])

# %% [markdown]
# ### What the paper did not print
#
# The paper leaves δ1, δ2, the filter states x2f(0) of (16) and x3f(0) of (23) (eq16, eq23),
# z(0), ia(0), â(0) and its integration open. `dsclab fit` inferred them from the paper's own
# figures (the shipped scenario `paper-fitted`); the runs above keep the stated assumptions.

# %%
from dsclab.verify.report.fit_section import fit_section
from dsclab.verify.studies.paper_data import compares_with_paper

display(*fit_section(outputs, figures=outputs.figures("fit"),
                     compares=compares_with_paper(scenario)))

# %% [markdown]
# ### Your path, your motors, your controller rate
#
# Beyond the paper: the shipped path examples (flat outputs through (9)), the paper's run with
# actuator limits and frozen adaptation, and the slowest controller rate. Theorem 1 assumes
# none of these (no limits, a continuous-time controller, exact measurements).

# %%
display(*[x for x in (outputs.table("examples/examples.txt"),
                      outputs.table("antiwindup/antiwindup.txt"),
                      outputs.table("sample-rate/sample_rate.txt"),
                      *outputs.figures("realism")) if x])

# %% [markdown]
# ### Other figures of this run
#
# Any other figure `dsclab paper` wrote into this directory.

# %%
display(*outputs.leftover())

# %% [markdown]
# ## All checks
#
# Every check of `dsclab check`, in the paper's order, with the verdict it gave above. A
# check registered after this notebook was written is run here too.

# %%
missing = checks.remaining()
if missing:
    display(Note("Checks not placed in a step above: " + ", ".join(missing)))
    checks.run(*missing)
checks.table()
