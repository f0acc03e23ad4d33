/* The AUV model's hot arithmetic over columns (copies), for flatloops/models/compiled_columns.py.
 *
 * Each function is the NumPy columns form of flatloops/models/auv.py (AUVModel.drift,
 * AUVModel.input_for) and flatloops/method/kinematics.py (PlanarYaw.rate, PlanarYaw.pull_back)
 * written operation for operation in the same order, so that with -ffp-contract=off (no fused
 * multiply-add) every value is bitwise the NumPy one: IEEE addition, multiplication and division
 * are correctly rounded either way, fabs is exact, and cos/sin are the C library's, which
 * math.cos/math.sin (the NumPy form's cos_sin) call too. The tests hold them bitwise equal.
 *
 * Arrays are row-major (3, m): row i holds entry i of every copy. p holds the parameters
 * (Mu, Mv, Mr, Xu, Yv, Nr, Du, Dv, Dr).
 */
#include <math.h>

enum { MU, MV, MR, XU, YV, NR, DU, DV, DR };

/* f(x) of AUVModel.drift */
void auv_drift(const double *p, const double *x46, double *out, long m) {
  const double *u = x46, *v = x46 + m, *r = x46 + 2 * m;
  for (long j = 0; j < m; j++) {
    out[j] = (p[MV] * v[j] * r[j] - p[XU] * u[j] - p[DU] * u[j] * fabs(u[j])) / p[MU];
    out[m + j] = (-p[MU] * u[j] * r[j] - p[YV] * v[j] - p[DV] * v[j] * fabs(v[j])) / p[MV];
    out[2 * m + j] = ((p[MU] - p[MV]) * u[j] * v[j] - p[NR] * r[j] - p[DR] * r[j] * fabs(r[j])) / p[MR];
  }
}

/* g^-1 (a - f) in the closed form of AUVModel.input_for */
void auv_input_for(const double *p, const double *x46, const double *a, double *out, long m) {
  const double *u = x46, *v = x46 + m, *r = x46 + 2 * m;
  for (long j = 0; j < m; j++) {
    out[j] = p[MU] * a[j] - p[MV] * v[j] * r[j] + p[XU] * u[j] + p[DU] * u[j] * fabs(u[j]);
    out[m + j] = p[MV] * a[m + j] + p[MU] * u[j] * r[j] + p[YV] * v[j] + p[DV] * v[j] * fabs(v[j]);
    out[2 * m + j] = p[MR] * a[2 * m + j] - (p[MU] - p[MV]) * u[j] * v[j] + p[NR] * r[j]
                     + p[DR] * r[j] * fabs(r[j]);
  }
}

/* R(psi) x46 of PlanarYaw.rate */
void planar_rate(const double *x13, const double *x46, double *out, long m) {
  const double *psi = x13 + 2 * m, *u = x46, *v = x46 + m, *r = x46 + 2 * m;
  for (long j = 0; j < m; j++) {
    double c = cos(psi[j]), s = sin(psi[j]);
    out[j] = c * u[j] - s * v[j];
    out[m + j] = s * u[j] + c * v[j];
    out[2 * m + j] = r[j];
  }
}

/* (R^T w, d/dt(R^T) w + R^T w') of PlanarYaw.pull_back */
void planar_pull_back(const double *x13, const double *x46, const double *w, const double *wd,
                      double *star, double *star_dot, long m) {
  const double *psi = x13 + 2 * m, *r = x46 + 2 * m;
  for (long j = 0; j < m; j++) {
    double c = cos(psi[j]), s = sin(psi[j]);
    double w0 = w[j], w1 = w[m + j], d0 = wd[j], d1 = wd[m + j];
    star[j] = c * w0 + s * w1;
    star[m + j] = -s * w0 + c * w1;
    star[2 * m + j] = w[2 * m + j];
    star_dot[j] = c * d0 + s * d1 + r[j] * (-s * w0 + c * w1);
    star_dot[m + j] = -s * d0 + c * d1 + r[j] * (-c * w0 - s * w1);
    star_dot[2 * m + j] = wd[2 * m + j];
  }
}

/* The two-stage successive loops of flatloops/method/loops.py (successive_loops) on the AUV, in
 * one call: every stage's arithmetic in the NumPy columns form's order, through the functions
 * above (which that form calls one by one), so that each value is bitwise that form's.
 *
 * ref: the reference jet alpha_0 (rows p, v, a; each (3, m)); k1: stage 1's gains as a jet
 * (2 rows), k2: stage 2's; sigma: the disturbance estimate subtracted from stage 2's rate (or
 * NULL); backstepping: nonzero adds the cross term R^T z1 (Eq. 66) to stage 2's rate.
 * Out: u (3, m), the jet of x46* (2 rows), z1 = x13 - p and z2 = x46 - x46*. work: 5 rows of
 * (3, m). V is left to the caller (a BLAS dot per copy in NumPy, as the single run's). */
void auv_loops(const double *p, const double *x13, const double *x46, const double *ref,
               const double *k1, const double *k2, const double *sigma, long backstepping,
               double *u, double *star, double *z1, double *z2, double *work, long m) {
  const long n = 3 * m;
  const double *ref_p = ref, *ref_v = ref + n, *ref_a = ref + 2 * n;
  double *rx46 = work, *rate = work + n, *cross = work + 3 * n, *scratch = work + 4 * n;
  double *star_dot = star + n;
  planar_rate(x13, x46, rx46, m);               /* states[0][1] = R x46 */
  for (long i = 0; i < n; i++) {                /* z = states[0] - alpha[:2]; rate = alpha[1:3] - K1 z */
    double zd;
    z1[i] = x13[i] - ref_p[i];
    zd = rx46[i] - ref_v[i];
    rate[i] = ref_v[i] - k1[i] * z1[i];
    rate[n + i] = ref_a[i] - k1[n + i] * zd;
  }
  planar_pull_back(x13, x46, rate, rate + n, star, star_dot, m);  /* alpha_1 = (x46*, x46*') */
  if (backstepping)                             /* coupling_transpose: R^T z1 */
    planar_pull_back(x13, x46, z1, z1, cross, scratch, m);
  for (long i = 0; i < n; i++) {                /* z = x46 - x46*; rate = x46*' - K2 z (- cross - sigma) */
    double r;
    z2[i] = x46[i] - star[i];
    r = star_dot[i] - k2[i] * z2[i];
    if (backstepping) r = r - cross[i];
    if (sigma) r = r - sigma[i];
    rate[i] = r;
  }
  auv_input_for(p, x46, rate, u, m);            /* u = g^-1 (rate - f) */
}

/* ctc's law (flatloops/controllers/ctc.py, CTC.step) on the AUV in one call, in that columns
 * form's order: stage 1 of the loops (outer_loop), then eta'' = a - (K1 + K2)(R x46 - v) -
 * K1 K2 e13, nu' from the pull-back and u = g^-1 (nu' - f). ref: rows p, v, a (each (3, m));
 * k1, k2: (3, m). Out: u, the jet of x46* (2 rows), e13 and e46 (each (3, m)). work: 5 rows. V
 * is left to the caller (a BLAS dot per copy). */
void auv_ctc(const double *p, const double *x13, const double *x46, const double *ref,
             const double *k1, const double *k2, double *u, double *star, double *e13, double *e46,
             double *work, long m) {
  const long n = 3 * m;
  const double *ref_p = ref, *ref_v = ref + n, *ref_a = ref + 2 * n;
  double *eta_dot = work, *w = work + n, *w_dot = work + 2 * n, *nu_dot = work + 3 * n,
         *unused = work + 4 * n;
  planar_rate(x13, x46, eta_dot, m);
  for (long i = 0; i < n; i++) {          /* outer_loop: e13, w, w' */
    e13[i] = x13[i] - ref_p[i];
    w[i] = ref_v[i] - k1[i] * e13[i];
    w_dot[i] = ref_a[i] - k1[i] * (eta_dot[i] - ref_v[i]);
  }
  planar_pull_back(x13, x46, w, w_dot, star, star + n, m);
  for (long i = 0; i < n; i++) {          /* e46; eta'' */
    e46[i] = x46[i] - star[i];
    w_dot[i] = ref_a[i] - (k1[i] + k2[i]) * (eta_dot[i] - ref_v[i]) - (k1[i] * k2[i]) * e13[i];
  }
  planar_pull_back(x13, x46, eta_dot, w_dot, unused, nu_dot, m);
  auv_input_for(p, x46, nu_dot, u, m);
}

/* smc's law (flatloops/controllers/sliding_mode.py, SlidingMode.step) on the AUV in one call,
 * in that columns form's order: s = (R x46 - v) + lam e, eta'' = a - lam e' - k2 s -
 * eta clip(s / phi, -1, 1) (NaN passes as np.clip passes it), x46* from the pull-back of
 * v - lam e, nu' from that of eta'', u = g^-1 (nu' - f). lam, k2: (3, m); phi, eta: (m). Out: u,
 * x46* and s (each (3, m)). work: 5 rows. V is left to the caller. */
void auv_smc(const double *p, const double *x13, const double *x46, const double *ref,
             const double *lam, const double *k2, const double *phi, const double *eta, double *u,
             double *star, double *s, double *work, long m) {
  const long n = 3 * m;
  const double *ref_p = ref, *ref_v = ref + n, *ref_a = ref + 2 * n;
  double *eta_dot = work, *eta_ddot = work + n, *w = work + 2 * n, *nu_dot = work + 3 * n,
         *unused = work + 4 * n;
  planar_rate(x13, x46, eta_dot, m);
  for (long i = 0; i < n; i++) {
    const long j = i % m;                 /* the copy: phi and eta are per copy */
    double e = x13[i] - ref_p[i], e_dot = eta_dot[i] - ref_v[i], q, clipped;
    s[i] = e_dot + lam[i] * e;
    q = s[i] / phi[j];
    clipped = q < -1.0 ? -1.0 : (q > 1.0 ? 1.0 : q);
    eta_ddot[i] = ref_a[i] - lam[i] * e_dot - k2[i] * s[i] - eta[j] * clipped;
    w[i] = ref_v[i] - lam[i] * e;
  }
  planar_pull_back(x13, x46, w, ref_v, star, unused, m);
  planar_pull_back(x13, x46, eta_dot, eta_ddot, unused, nu_dot, m);
  auv_input_for(p, x46, nu_dot, u, m);
}
