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
