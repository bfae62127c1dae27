/* Embedded Runge-Kutta drivers, compiled as two CasADi external functions:
 *   DP_METHOD 5   Dormand-Prince 5(4), Hairer's DOPRI5: FSAL, PI step control,
 *                 hinit, the 4th-order dense output of contd5;
 *   DP_METHOD 853 Dormand-Prince 8(5,3), Hairer's DOP853 as ported by scipy
 *                 (scipy/integrate/_ivp/rk.py, class DOP853): 12 stages + FSAL,
 *                 the combined E3/E5 error estimate, scipy's step-size control
 *                 (safety 0.9, factors 0.2 .. 10, exponent -1/8), and the
 *                 7th-order dense output whose 3 extra stages are computed only for
 *                 steps that contain an output sample.
 *
 * This file is appended to the CasADi-generated C of
 *   adaptive_rhs(t, X[NX], p[NP], d[2]) -> Xdot[NX]
 *   adaptive_outputs(t, X[NX], p[NP], d[2]) -> Y[NY]
 * after these definitions (written by dsclab.verify.sim.adaptive):
 *   DP_METHOD (5 or 853), DP_NX, DP_NY, DP_NP, DP_K (samples per call), DP_NJ and
 *   DP_JUMPS (the times where the right-hand side jumps, sorted; DP_NJ may be 0).
 *
 * adaptive_chunk(X0[NX], q[NP+6], E[3xK]) -> (X[NX x K], Y[NY x K], info[9])
 * adaptive_final(X0[NX], q[NP+6], E[3xK]) -> (Xf[NX], info[9])
 *   q = (p, dt, rtol, atol, h0, max_steps, m): h0 <= 0 asks for Hairer's hinit;
 *   only the first m columns of E are used.  Column k of E is (t_k, d1, d2): the
 *   input d is held over [t_k, t_k+1).  X[:, k] is the state at t_k+1 (t_k + dt
 *   for the last column),
 *   Y[:, k] the outputs at t_k.  The integration stops exactly (and restarts the
 *   FSAL stage) where d changes, at every DP_JUMPS time and at the end.
 *   info = (status, t, h, accepted steps, rejected steps, rhs evaluations,
 *           next step size, hard stops, samples done); status 0 ok, 1 step-size collapse
 *   (h < 1e-12 max(1, |t|)), 2 more than max_steps attempts, 3 an evaluation
 *   error.  On failure, t and h say where; columns from the failing sample on
 *   are left untouched.
 *
 * No global or static mutable state: all memory comes from the caller's w, so
 * the functions are reentrant (CasADi may map them over threads).
 *
 * Coefficients.  DOPRI5: J. R. Dormand and P. J. Prince (1980) and the dense
 * output of E. Hairer, S. P. Norsett and G. Wanner, "Solving Ordinary Differential
 * Equations I: Nonstiff Problems", 2nd ed., Springer 1993, Sec. II.5-6 (code
 * DOPRI5).  DOP853: the same book, Sec. II.10 (code DOP853), in the tables of
 * scipy's port, scipy/integrate/_ivp/dop853_coefficients.py (scipy is
 * BSD-3-Clause licensed, Copyright (c) 2001-2002 Enthought, Inc. and 2003-2024
 * SciPy Developers).  The DOP853 tables below were written once, at full double
 * precision (shortest round-trip repr), by:
 *   import scipy.integrate._ivp.dop853_coefficients as c
 *   for name in ("A", "B", "C", "E3", "E5", "D"): print(name, getattr(c, name).tolist())
 * This C does not use scipy.
 */
#include <math.h>

#ifndef DP_METHOD
#define DP_METHOD 5
#endif
#define DP_NQ (DP_NP + 6)
#define DP_NINFO 9
#if DP_METHOD == 853
#define DP_NK 16              /* stages: 12, the FSAL stage (index 12), 3 for the dense output */
#define DP_FSAL 12
#define DP_NR 8               /* dense output: F[0..6] and y_old */
#define DP_HINIT_EXP 0.125    /* 1 / (error estimator order 7 + 1) */
#elif DP_METHOD == 5
#define DP_NK 7
#define DP_FSAL 6
#define DP_NR 5
#define DP_HINIT_EXP 0.2
#else
#error "DP_METHOD must be 5 (DOPRI5) or 853 (DOP853)"
#endif
#define DP_NV (3 + DP_NK + DP_NR)   /* state-sized vectors in w */
static const casadi_int dp_s_x[3] = {DP_NX, 1, 1};
static const casadi_int dp_s_q[3] = {DP_NQ, 1, 1};
static const casadi_int dp_s_e[3] = {3, DP_K, 1};
static const casadi_int dp_s_xk[3] = {DP_NX, DP_K, 1};
static const casadi_int dp_s_yk[3] = {DP_NY, DP_K, 1};
static const casadi_int dp_s_info[3] = {DP_NINFO, 1, 1};
#if DP_NJ > 0
static const casadi_real dp_jumps[DP_NJ] = DP_JUMPS;
#endif

typedef struct {
  const casadi_real** arg;
  casadi_real** res;
  casadi_int* iw;
  casadi_real* w;
  const casadi_real* p;
  casadi_real d[2];
  casadi_real tt;
  double nfev;
} dp_ctx;

static int dp_f(dp_ctx* c, casadi_real t, const casadi_real* x, casadi_real* xdot) {
  c->tt = t;
  c->arg[0] = &c->tt; c->arg[1] = x; c->arg[2] = c->p; c->arg[3] = c->d;
  c->res[0] = xdot;
  c->nfev += 1.0;
  return adaptive_rhs(c->arg, c->res, c->iw, c->w, 0);
}

static int dp_out(dp_ctx* c, casadi_real t, const casadi_real* x, casadi_real* y) {
  c->tt = t;
  c->arg[0] = &c->tt; c->arg[1] = x; c->arg[2] = c->p; c->arg[3] = c->d;
  c->res[0] = y;
  return adaptive_outputs(c->arg, c->res, c->iw, c->w, 0);
}

/* Hairer's hinit (order DP_HINIT_EXP = 1 / (order + 1)); y1, f1 are scratch. */
static int dp_hinit(dp_ctx* c, casadi_real t, const casadi_real* y, const casadi_real* f0,
                    casadi_real* y1, casadi_real* f1, casadi_real rtol, casadi_real atol,
                    casadi_real hmax, casadi_real* h_out) {
  casadi_real dnf = 0, dny = 0, der2 = 0, der12, h, h1, sk;
  int i;
  for (i = 0; i < DP_NX; ++i) {
    sk = atol + rtol * fabs(y[i]);
    dnf += (f0[i] / sk) * (f0[i] / sk);
    dny += (y[i] / sk) * (y[i] / sk);
  }
  h = (dnf <= 1e-10 || dny <= 1e-10) ? 1e-6 : sqrt(dny / dnf) * 0.01;
  if (h > hmax) h = hmax;
  for (i = 0; i < DP_NX; ++i) y1[i] = y[i] + h * f0[i];
  if (dp_f(c, t + h, y1, f1)) return 1;
  for (i = 0; i < DP_NX; ++i) {
    sk = atol + rtol * fabs(y[i]);
    der2 += ((f1[i] - f0[i]) / sk) * ((f1[i] - f0[i]) / sk);
  }
  der2 = sqrt(der2) / h;
  der12 = fmax(fabs(der2), sqrt(dnf));
  h1 = der12 <= 1e-15 ? fmax(1e-6, h * 1e-3) : pow(0.01 / der12, DP_HINIT_EXP);
  h = fmin(fmin(100 * h, h1), hmax);
  *h_out = h;
  return 0;
}

/* out = base + h * sum_j coef[j] K[j] over j < n, as axpys (zero coefficients skipped). */
static void dp_comb(casadi_real* out, const casadi_real* base, casadi_real h,
                    const casadi_real* coef, casadi_real* const* K, int n) {
  int i, j;
  for (i = 0; i < DP_NX; ++i) out[i] = base[i];
  for (j = 0; j < n; ++j) {
    casadi_real a = h * coef[j];
    const casadi_real* kj = K[j];
    if (coef[j] == 0) continue;
    for (i = 0; i < DP_NX; ++i) out[i] += a * kj[i];
  }
}

/* Step-size controller state. */
typedef struct {
  casadi_real facold;
} dp_ctrl;

#if DP_METHOD == 853
/* ---------------------------------------------------------------- DOP853 tables */
static const casadi_real dp_A[16][16] = {
  {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0},
  {0.05260015195876773, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0},
  {0.0197250569845379, 0.0591751709536137, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0},
  {0.02958758547680685, 0.0, 0.08876275643042054, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0},
  {0.2413651341592667, 0.0, -0.8845494793282861, 0.924834003261792, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0},
  {0.037037037037037035, 0.0, 0.0, 0.17082860872947386, 0.12546768756682242, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0},
  {0.037109375, 0.0, 0.0, 0.17025221101954405, 0.06021653898045596, -0.017578125, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0},
  {0.03709200011850479, 0.0, 0.0, 0.17038392571223998, 0.10726203044637328, -0.015319437748624402, 0.008273789163814023, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0},
  {0.6241109587160757, 0.0, 0.0, -3.3608926294469414, -0.868219346841726, 27.59209969944671, 20.154067550477894, -43.48988418106996, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0},
  {0.47766253643826434, 0.0, 0.0, -2.4881146199716677, -0.590290826836843, 21.230051448181193, 15.279233632882423, -33.28821096898486, -0.020331201708508627, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0},
  {-0.9371424300859873, 0.0, 0.0, 5.186372428844064, 1.0914373489967295, -8.149787010746927, -18.52006565999696, 22.739487099350505, 2.4936055526796523, -3.0467644718982196, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0},
  {2.273310147516538, 0.0, 0.0, -10.53449546673725, -2.0008720582248625, -17.9589318631188, 27.94888452941996, -2.8589982771350235, -8.87285693353063, 12.360567175794303, 0.6433927460157636, 0.0, 0.0, 0.0, 0.0, 0.0},
  {0.054293734116568765, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003, -5.801203960010585, 0.3111643669578199, -0.1521609496625161, 0.20136540080403034, 0.04471061572777259, 0.0, 0.0, 0.0, 0.0},
  {0.056167502283047954, 0.0, 0.0, 0.0, 0.0, 0.0, 0.25350021021662483, -0.2462390374708025, -0.12419142326381637, 0.15329179827876568, 0.00820105229563469, 0.007567897660545699, -0.008298, 0.0, 0.0, 0.0},
  {0.03183464816350214, 0.0, 0.0, 0.0, 0.0, 0.028300909672366776, 0.053541988307438566, -0.05492374857139099, 0.0, 0.0, -0.00010834732869724932, 0.0003825710908356584, -0.00034046500868740456, 0.1413124436746325, 0.0, 0.0},
  {-0.42889630158379194, 0.0, 0.0, 0.0, 0.0, -4.697621415361164, 7.683421196062599, 4.06898981839711, 0.3567271874552811, 0.0, 0.0, 0.0, -0.0013990241651590145, 2.9475147891527724, -9.15095847217987, 0.0}};
static const casadi_real dp_B[12] = {
  0.054293734116568765, 0.0, 0.0,
  0.0, 0.0, 4.450312892752409,
  1.8915178993145003, -5.801203960010585, 0.3111643669578199,
  -0.1521609496625161, 0.20136540080403034, 0.04471061572777259};
static const casadi_real dp_C[16] = {
  0.0, 0.05260015195876773, 0.0789002279381516,
  0.1183503419072274, 0.2816496580927726, 0.3333333333333333,
  0.25, 0.3076923076923077, 0.6512820512820513,
  0.6, 0.8571428571428571, 1.0,
  1.0, 0.1, 0.2,
  0.7777777777777778};
static const casadi_real dp_E3[13] = {
  -0.18980075407240762, 0.0, 0.0,
  0.0, 0.0, 4.450312892752409,
  1.8915178993145003, -5.801203960010585, -0.4226823213237919,
  -0.1521609496625161, 0.20136540080403034, 0.02265179219836082,
  0.0};
static const casadi_real dp_E5[13] = {
  0.01312004499419488, 0.0, 0.0,
  0.0, 0.0, -1.2251564463762044,
  -0.4957589496572502, 1.6643771824549864, -0.35032884874997366,
  0.3341791187130175, 0.08192320648511571, -0.022355307863886294,
  0.0};
static const casadi_real dp_D[4][16] = {
  {-8.428938276109013, 0.0, 0.0, 0.0, 0.0, 0.5667149535193777, -3.0689499459498917, 2.38466765651207, 2.117034582445028, -0.871391583777973, 2.2404374302607883, 0.6315787787694688, -0.08899033645133331, 18.148505520854727, -9.194632392478356, -4.436036387594894},
  {10.427508642579134, 0.0, 0.0, 0.0, 0.0, 242.28349177525817, 165.20045171727028, -374.5467547226902, -22.113666853125306, 7.733432668472264, -30.674084731089398, -9.332130526430229, 15.697238121770845, -31.139403219565178, -9.35292435884448, 35.81684148639408},
  {19.985053242002433, 0.0, 0.0, 0.0, 0.0, -387.0373087493518, -189.17813819516758, 527.8081592054236, -11.57390253995963, 6.8812326946963, -1.0006050966910838, 0.7777137798053443, -2.778205752353508, -60.19669523126412, 84.32040550667716, 11.99229113618279},
  {-25.69393346270375, 0.0, 0.0, 0.0, 0.0, -154.18974869023643, -231.5293791760455, 357.6391179106141, 93.40532418362432, -37.45832313645163, 104.0996495089623, 29.8402934266605, -43.53345659001114, 96.32455395918828, -39.17726167561544, -149.72683625798564}};

/* One attempt from (t, y) with K[0] = f(t, y): stages K[1..11], ynew, K[12] = f(tn, ynew)
 * and scipy's combined E3/E5 error norm (K[13], K[14] are scratch here).  Returns nonzero
 * on an evaluation error. */
static int dp_attempt(dp_ctx* c, casadi_real t, casadi_real hs, casadi_real tn,
                      const casadi_real* y, casadi_real** K, casadi_real* ynew,
                      casadi_real* ys, casadi_real rtol, casadi_real atol, casadi_real* err) {
  casadi_real e5 = 0, e3 = 0, sk, a5, a3, denom;
  casadi_real *w5 = K[13], *w3 = K[14];
  int s, i;
  for (s = 1; s < 12; ++s) {
    dp_comb(ys, y, hs, dp_A[s], K, s);
    if (dp_f(c, t + dp_C[s] * hs, ys, K[s])) return 1;
  }
  dp_comb(ynew, y, hs, dp_B, K, 12);
  if (dp_f(c, tn, ynew, K[12])) return 1;
  for (i = 0; i < DP_NX; ++i) { w5[i] = 0; w3[i] = 0; }
  dp_comb(w5, w5, 1.0, dp_E5, K, 13);
  dp_comb(w3, w3, 1.0, dp_E3, K, 13);
  for (i = 0; i < DP_NX; ++i) {
    sk = atol + rtol * fmax(fabs(y[i]), fabs(ynew[i]));
    a5 = w5[i] / sk; a3 = w3[i] / sk;
    e5 += a5 * a5;
    e3 += a3 * a3;
  }
  if (e5 == 0 && e3 == 0) { *err = 0; return 0; }
  denom = e5 + 0.01 * e3;
  *err = fabs(hs) * e5 / sqrt(denom * DP_NX);
  return 0;
}

/* scipy's controller: returns 1 if accepted; *hnew is the next step. */
static int dp_control(dp_ctrl* ctl, casadi_real err, casadi_real hs, int rejected_before,
                      casadi_real* hnew) {
  const casadi_real safety = 0.9, min_factor = 0.2, max_factor = 10.0, expo = -1.0 / 8.0;
  casadi_real factor;
  (void)ctl;
  if (err < 1) {
    factor = err == 0 ? max_factor : fmin(max_factor, safety * pow(err, expo));
    if (rejected_before) factor = fmin(1.0, factor);
    *hnew = hs * factor;
    return 1;
  }
  *hnew = hs * fmax(min_factor, safety * pow(err, expo));
  return 0;
}

/* The 3 extra stages and F of the 7th-order interpolant of the step just accepted
 * (y_old -> ynew over hs, K[0..12] of that step); R[7] keeps y_old. */
static int dp_dense(dp_ctx* c, casadi_real t_old, casadi_real hs, const casadi_real* y_old,
                    const casadi_real* ynew, casadi_real** K, casadi_real* ys, casadi_real** R) {
  casadi_real dy;
  int s, i, r;
  for (s = 13; s < 16; ++s) {
    dp_comb(ys, y_old, hs, dp_A[s], K, s);
    if (dp_f(c, t_old + dp_C[s] * hs, ys, K[s])) return 1;
  }
  for (r = 0; r < 4; ++r) {
    for (i = 0; i < DP_NX; ++i) ys[i] = 0;
    dp_comb(R[3 + r], ys, hs, dp_D[r], K, 16);
  }
  for (i = 0; i < DP_NX; ++i) {
    dy = ynew[i] - y_old[i];
    R[0][i] = dy;
    R[1][i] = hs * K[0][i] - dy;
    R[2][i] = 2 * dy - hs * (K[12][i] + K[0][i]);
    R[7][i] = y_old[i];
  }
  return 0;
}

/* The interpolant at th = (t - t_old) / h in [0, 1]. */
static void dp_interp(casadi_real th, casadi_real* const* R, casadi_real* out) {
  casadi_real th1 = 1 - th, v;
  int i;
  for (i = 0; i < DP_NX; ++i) {
    v = R[6][i] * th;
    v = (v + R[5][i]) * th1;
    v = (v + R[4][i]) * th;
    v = (v + R[3][i]) * th1;
    v = (v + R[2][i]) * th;
    v = (v + R[1][i]) * th1;
    v = (v + R[0][i]) * th;
    out[i] = v + R[7][i];
  }
}

#else
/* ---------------------------------------------------------------- DOPRI5 */
static const casadi_real dp_c[7] = {0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0};
static const casadi_real dp_a[7][6] = {
  {0, 0, 0, 0, 0, 0},
  {0.2, 0, 0, 0, 0, 0},
  {3.0 / 40.0, 9.0 / 40.0, 0, 0, 0, 0},
  {44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0, 0, 0},
  {19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0, 0, 0},
  {9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0, 0},
  {35.0 / 384.0, 0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0}};
static const casadi_real dp_e[7] = {71.0 / 57600.0, 0, -71.0 / 16695.0, 71.0 / 1920.0,
                                    -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0};
static const casadi_real dp_d[7] = {-12715105075.0 / 11282082432.0, 0,
                                    87487479700.0 / 32700410799.0,
                                    -10690763975.0 / 1880347072.0,
                                    701980252875.0 / 199316789632.0,
                                    -1453857185.0 / 822651844.0, 69997945.0 / 29380423.0};

static int dp_attempt(dp_ctx* c, casadi_real t, casadi_real hs, casadi_real tn,
                      const casadi_real* y, casadi_real** K, casadi_real* ynew,
                      casadi_real* ys, casadi_real rtol, casadi_real atol, casadi_real* err) {
  casadi_real sk, e = 0, ei;
  int s, i;
  for (s = 1; s < 7; ++s) {
    casadi_real* dst = s == 6 ? ynew : ys;
    dp_comb(dst, y, hs, dp_a[s], K, s);
    if (dp_f(c, s >= 5 ? tn : t + dp_c[s] * hs, dst, K[s])) return 1;
  }
  for (i = 0; i < DP_NX; ++i) ys[i] = 0;
  dp_comb(ys, ys, hs, dp_e, K, 7);
  for (i = 0; i < DP_NX; ++i) {
    sk = atol + rtol * fmax(fabs(y[i]), fabs(ynew[i]));
    ei = ys[i] / sk;
    e += ei * ei;
  }
  *err = sqrt(e / DP_NX);
  return 0;
}

/* Hairer's PI controller of DOPRI5 (beta 0.04). */
static int dp_control(dp_ctrl* ctl, casadi_real err, casadi_real hs, int rejected_before,
                      casadi_real* hnew) {
  const casadi_real safe = 0.9, facc1 = 5.0, facc2 = 0.1, beta = 0.04;
  const casadi_real expo1 = 0.2 - beta * 0.75;
  casadi_real fac11 = pow(err, expo1), fac;
  if (err <= 1.0) {
    fac = fac11 / pow(ctl->facold, beta);
    fac = fmax(facc2, fmin(facc1, fac / safe));
    *hnew = hs / fac;
    ctl->facold = fmax(err, 1e-4);
    if (rejected_before) *hnew = fmin(*hnew, hs);
    return 1;
  }
  *hnew = hs / fmin(facc1, fac11 / safe);
  return 0;
}

static int dp_dense(dp_ctx* c, casadi_real t_old, casadi_real hs, const casadi_real* y_old,
                    const casadi_real* ynew, casadi_real** K, casadi_real* ys, casadi_real** R) {
  casadi_real ydiff, bspl, acc;
  int i, j;
  (void)c; (void)t_old; (void)ys;
  for (i = 0; i < DP_NX; ++i) {
    ydiff = ynew[i] - y_old[i];
    bspl = hs * K[0][i] - ydiff;
    R[0][i] = y_old[i]; R[1][i] = ydiff; R[2][i] = bspl;
    R[3][i] = ydiff - hs * K[6][i] - bspl;
    acc = 0;
    for (j = 0; j < 7; ++j) acc += dp_d[j] * K[j][i];
    R[4][i] = hs * acc;
  }
  return 0;
}

static void dp_interp(casadi_real th, casadi_real* const* R, casadi_real* out) {
  casadi_real th1 = 1 - th;
  int i;
  for (i = 0; i < DP_NX; ++i)
    out[i] = R[0][i] + th * (R[1][i] + th1 * (R[2][i] + th * (R[3][i] + th1 * R[4][i])));
}
#endif

/* Advance (Xout/Yout/xf may be NULL).  Returns the status. */
static int dp_run(dp_ctx* c, const casadi_real* x0, const casadi_real* q, const casadi_real* E,
                  casadi_real* Xout, casadi_real* Yout, casadi_real* xf, casadi_real* info,
                  casadi_real* v) {
  casadi_real dt = q[DP_NP], rtol = q[DP_NP + 1], atol = q[DP_NP + 2], h = q[DP_NP + 3];
  double max_steps = q[DP_NP + 4];
  casadi_int m = (casadi_int)q[DP_NP + 5], k, next_change = 0, ji = 0;
  casadi_real *y = v, *y1 = v + DP_NX, *ys = v + 2 * DP_NX, *tmp;
  casadi_real *K[DP_NK], *R[DP_NR];
  casadi_real t, t_old = 0, h_done = 0, t_end, hnew, err;
  dp_ctrl ctl;
  double steps = 0, rejected = 0, stops = 0;
  int status = 0, have_dense = 0, need_k1 = 1, reject = 0, i;
  int dense = Xout != 0 || Yout != 0;
  for (i = 0; i < DP_NK; ++i) K[i] = v + (3 + i) * DP_NX;
  for (i = 0; i < DP_NR; ++i) R[i] = v + (3 + DP_NK + i) * DP_NX;
  ctl.facold = 1e-4;
  if (m > DP_K) m = DP_K;
  if (m < 1) m = 0;
  t = E[0];
  t_end = m > 0 ? E[3 * (m - 1)] + dt : t;
  for (i = 0; i < DP_NX; ++i) y[i] = x0[i];
  c->nfev = 0;
  for (k = 0; k < m && status == 0; ++k) {
    casadi_real tk = E[3 * k], target = k + 1 < m ? E[3 * (k + 1)] : t_end, stop;
    if (k == 0 || E[3 * k + 1] != c->d[0] || E[3 * k + 2] != c->d[1]) {
      /* d changes here: we are exactly at t_k (it was a stop) */
      c->d[0] = E[3 * k + 1]; c->d[1] = E[3 * k + 2];
      need_k1 = 1;
      for (next_change = k + 1; next_change < m; ++next_change)
        if (E[3 * next_change + 1] != c->d[0] || E[3 * next_change + 2] != c->d[1]) break;
    }
    if (Yout) {   /* outputs at t_k, from the state or the dense output */
      const casadi_real* xs = y;
      if (Xout && k > 0) {
        xs = Xout + DP_NX * (k - 1);   /* the state at t_k, interpolated once (below) */
      } else if (have_dense && tk < t) {
        casadi_real th = (tk - t_old) / h_done;
        dp_interp(th < 0 ? 0 : (th > 1 ? 1 : th), R, ys);
        xs = ys;
      }
      if (dp_out(c, tk, xs, Yout + DP_NY * k)) { status = 3; break; }
    }
    /* next hard stop: the next change of d, the next jump, or the end */
    stop = next_change < m ? E[3 * next_change] : t_end;
    while (t < target && status == 0) {
      casadi_real lim = stop, tn, hs;
      int landing;
#if DP_NJ > 0
      while (ji < DP_NJ && dp_jumps[ji] <= t) ++ji;
      if (ji < DP_NJ && dp_jumps[ji] < lim) lim = dp_jumps[ji];
#endif
      if (need_k1) {
        if (dp_f(c, t, y, K[0])) { status = 3; break; }
        need_k1 = 0;
        if (h <= 0) {
          if (dp_hinit(c, t, y, K[0], y1, K[1], rtol, atol, t_end - t, &h)) {
            status = 3; break;
          }
        }
      }
      if (!(h >= 1e-12 * fmax(1.0, fabs(t)))) { status = 1; break; }
      if (steps + rejected >= max_steps) { status = 2; break; }
      hs = h;
      landing = (t + 1.01 * h - lim) >= 0;
      if (landing) hs = lim - t;
      tn = landing ? lim : t + hs;
      have_dense = 0;   /* the stages of the last step are overwritten now */
      if (dp_attempt(c, t, hs, tn, y, K, y1, ys, rtol, atol, &err)) { status = 3; break; }
      if (!isfinite(err)) {          /* NaN/inf in a stage: shrink hard, never accept */
        rejected += 1;
        reject = 1;
        h = hs * 0.2;
        continue;
      }
      if (dp_control(&ctl, err, hs, reject, &hnew)) {
        steps += 1;
        /* the interpolant only for a step that contains an output sample */
        if (dense && tn > target) {
          if (dp_dense(c, t, hs, y, y1, K, ys, R)) { status = 3; break; }
          have_dense = 1;
        }
        tmp = y; y = y1; y1 = tmp;                    /* y := y1 */
        tmp = K[0]; K[0] = K[DP_FSAL]; K[DP_FSAL] = tmp;   /* FSAL */
        t_old = t; t = tn; h_done = hs;
        reject = 0;
        if (landing) {
          stops += 1;
          /* keep the step the controller allowed before it was cut to land */
          if (hnew < h && hs < h) hnew = h;
#if DP_NJ > 0
          if (ji < DP_NJ && t == dp_jumps[ji]) need_k1 = 1;   /* f jumps here */
#endif
        }
        h = hnew;
      } else {
        h = hnew;
        reject = 1;
        rejected += 1;
      }
    }
    if (status) break;
    if (Xout) {  /* the state at t_k + dt */
      casadi_real* xo = Xout + DP_NX * k;
      if (have_dense && target < t) {
        casadi_real th = (target - t_old) / h_done;
        dp_interp(th < 0 ? 0 : (th > 1 ? 1 : th), R, xo);
      } else {
        for (i = 0; i < DP_NX; ++i) xo[i] = y[i];
      }
    }
  }
  if (xf) for (i = 0; i < DP_NX; ++i) xf[i] = y[i];
  info[0] = status; info[1] = t; info[2] = h; info[3] = steps; info[4] = rejected;
  info[5] = c->nfev; info[6] = h; info[7] = stops; info[8] = (casadi_real)k;
  return 0;
}

static void dp_sizes(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw,
                     casadi_int* sz_w) {
  casadi_int a1, r1, i1, w1, a2, r2, i2, w2;
  adaptive_rhs_work(&a1, &r1, &i1, &w1);
  adaptive_outputs_work(&a2, &r2, &i2, &w2);
  /* the caller's own argument and result pointers come first: ours follow them */
  *sz_arg = 3 + (a1 > a2 ? a1 : a2);
  *sz_res = 3 + (r1 > r2 ? r1 : r2);
  *sz_iw = i1 > i2 ? i1 : i2;
  *sz_w = (w1 > w2 ? w1 : w2) + DP_NV * DP_NX;
}

static int dp_entry(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w,
                    int chunk) {
  dp_ctx c;
  const casadi_real *x0 = arg[0], *q = arg[1], *E = arg[2];
  casadi_real *Xout = chunk ? res[0] : 0, *Yout = chunk ? res[1] : 0,
              *xf = chunk ? 0 : res[0], *info = chunk ? res[2] : res[1];
  casadi_real local_info[DP_NINFO];
  if (!x0 || !q || !E) return 1;
  c.arg = arg + 3; c.res = res + 3; c.iw = iw; c.w = w + DP_NV * DP_NX; c.p = q;
  c.d[0] = c.d[1] = 0; c.nfev = 0;
  return dp_run(&c, x0, q, E, Xout, Yout, xf, info ? info : local_info, w);
}

#define DP_EXTERNAL(NAME, CHUNK, NOUT)                                                      \
  CASADI_SYMBOL_EXPORT int NAME(const casadi_real** arg, casadi_real** res, casadi_int* iw, \
                                casadi_real* w, int mem) {                                  \
    (void)mem;                                                                              \
    return dp_entry(arg, res, iw, w, CHUNK);                                                \
  }                                                                                         \
  CASADI_SYMBOL_EXPORT int NAME##_checkout(void) { return 0; }                              \
  CASADI_SYMBOL_EXPORT void NAME##_release(int mem) { (void)mem; }                          \
  CASADI_SYMBOL_EXPORT void NAME##_incref(void) {}                                          \
  CASADI_SYMBOL_EXPORT void NAME##_decref(void) {}                                          \
  CASADI_SYMBOL_EXPORT casadi_int NAME##_n_in(void) { return 3; }                           \
  CASADI_SYMBOL_EXPORT casadi_int NAME##_n_out(void) { return NOUT; }                       \
  CASADI_SYMBOL_EXPORT casadi_real NAME##_default_in(casadi_int i) { (void)i; return 0; }   \
  CASADI_SYMBOL_EXPORT const char* NAME##_name_in(casadi_int i) {                           \
    switch (i) { case 0: return "X0"; case 1: return "q"; case 2: return "E";               \
                 default: return 0; }                                                       \
  }                                                                                         \
  CASADI_SYMBOL_EXPORT const casadi_int* NAME##_sparsity_in(casadi_int i) {                 \
    switch (i) { case 0: return dp_s_x; case 1: return dp_s_q; case 2: return dp_s_e;       \
                 default: return 0; }                                                       \
  }                                                                                         \
  CASADI_SYMBOL_EXPORT int NAME##_work(casadi_int* sz_arg, casadi_int* sz_res,              \
                                       casadi_int* sz_iw, casadi_int* sz_w) {               \
    casadi_int a, r, i, ww;                                                                 \
    dp_sizes(&a, &r, &i, &ww);                                                              \
    if (sz_arg) *sz_arg = a;                                                                \
    if (sz_res) *sz_res = r;                                                                \
    if (sz_iw) *sz_iw = i;                                                                  \
    if (sz_w) *sz_w = ww;                                                                   \
    return 0;                                                                               \
  }

DP_EXTERNAL(adaptive_chunk, 1, 3)
DP_EXTERNAL(adaptive_final, 0, 2)

CASADI_SYMBOL_EXPORT const char* adaptive_chunk_name_out(casadi_int i) {
  switch (i) { case 0: return "X"; case 1: return "Y"; case 2: return "info"; default: return 0; }
}
CASADI_SYMBOL_EXPORT const casadi_int* adaptive_chunk_sparsity_out(casadi_int i) {
  switch (i) { case 0: return dp_s_xk; case 1: return dp_s_yk; case 2: return dp_s_info;
               default: return 0; }
}
CASADI_SYMBOL_EXPORT const char* adaptive_final_name_out(casadi_int i) {
  switch (i) { case 0: return "Xf"; case 1: return "info"; default: return 0; }
}
CASADI_SYMBOL_EXPORT const casadi_int* adaptive_final_sparsity_out(casadi_int i) {
  switch (i) { case 0: return dp_s_x; case 1: return dp_s_info; default: return 0; }
}
