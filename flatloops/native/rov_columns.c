/* The ROV model's hot arithmetic over columns (copies), for flatloops/models/compiled_columns.py.
 *
 * Each function is the NumPy columns form of flatloops/method/attitude.py (EulerKinematics.rate,
 * .pull_back, .transpose, with rotation_entries) and flatloops/models/rov.py (ROVModel.drift)
 * written operation for operation in the same order, so that with -ffp-contract=off every value
 * is bitwise the NumPy one (as auv_columns.c; the tests hold them bitwise equal).
 *
 * Arrays are row-major (6, m): row i holds entry i of every copy. p (ROVModel.drift) holds
 * mass, inertia (3), added mass (6), weight - buoyancy, buoyancy, the centre of buoyancy (3),
 * linear damping (6), quadratic damping (6), the inertia diagonal (6).
 */
#include <math.h>

typedef struct { double r[3][3], cf, sf, ct, st; } Rot;

static Rot rotation_entries(double phi, double theta, double psi) {
  Rot o;
  double cf = cos(phi), sf = sin(phi), ct = cos(theta), st = sin(theta), cp = cos(psi), sp = sin(psi);
  o.r[0][0] = cp * ct;
  o.r[0][1] = -sp * cf + cp * st * sf;
  o.r[0][2] = sp * sf + cp * cf * st;
  o.r[1][0] = sp * ct;
  o.r[1][1] = cp * cf + sf * st * sp;
  o.r[1][2] = -cp * sf + st * sp * cf;
  o.r[2][0] = -st;
  o.r[2][1] = ct * sf;
  o.r[2][2] = ct * cf;
  o.cf = cf, o.sf = sf, o.ct = ct, o.st = st;
  return o;
}

#define AT(a, i) a[(i) * m + j]

/* J(eta) nu of EulerKinematics.rate */
void euler_rate(const double *x13, const double *x46, double *out, long m) {
  for (long j = 0; j < m; j++) {
    Rot o = rotation_entries(AT(x13, 3), AT(x13, 4), AT(x13, 5));
    double (*R)[3] = o.r;
    double u = AT(x46, 0), v = AT(x46, 1), w = AT(x46, 2), p = AT(x46, 3), q = AT(x46, 4), r = AT(x46, 5);
    double tt = o.st / o.ct;
    AT(out, 0) = R[0][0] * u + R[0][1] * v + R[0][2] * w;
    AT(out, 1) = R[1][0] * u + R[1][1] * v + R[1][2] * w;
    AT(out, 2) = R[2][0] * u + R[2][1] * v + R[2][2] * w;
    AT(out, 3) = p + o.sf * tt * q + o.cf * tt * r;
    AT(out, 4) = o.cf * q - o.sf * r;
    AT(out, 5) = o.sf / o.ct * q + o.cf / o.ct * r;
  }
}

/* (J^-1 w, its derivative along the flow) of EulerKinematics.pull_back */
void euler_pull_back(const double *x13, const double *x46, const double *w, const double *wd,
                     double *star, double *star_dot, long m) {
  for (long j = 0; j < m; j++) {
    Rot o = rotation_entries(AT(x13, 3), AT(x13, 4), AT(x13, 5));
    double (*R)[3] = o.r;
    double cf = o.cf, sf = o.sf, ct = o.ct, st = o.st;
    double p = AT(x46, 3), q = AT(x46, 4), r = AT(x46, 5);
    double w0 = AT(w, 0), w1 = AT(w, 1), w2 = AT(w, 2), w3 = AT(w, 3), w4 = AT(w, 4), w5 = AT(w, 5);
    double d0 = AT(wd, 0), d1 = AT(wd, 1), d2 = AT(wd, 2), d3 = AT(wd, 3), d4 = AT(wd, 4), d5 = AT(wd, 5);
    double a = R[0][0] * w0 + R[1][0] * w1 + R[2][0] * w2;
    double b = R[0][1] * w0 + R[1][1] * w1 + R[2][1] * w2;
    double c = R[0][2] * w0 + R[1][2] * w1 + R[2][2] * w2;
    double tt = st / ct;
    double phi_dot = p + sf * tt * q + cf * tt * r;
    double theta_dot = cf * q - sf * r;
    AT(star, 0) = a;
    AT(star, 1) = b;
    AT(star, 2) = c;
    AT(star, 3) = w3 - st * w5;
    AT(star, 4) = cf * w4 + sf * ct * w5;
    AT(star, 5) = -sf * w4 + cf * ct * w5;
    AT(star_dot, 0) = R[0][0] * d0 + R[1][0] * d1 + R[2][0] * d2 - (q * c - r * b);
    AT(star_dot, 1) = R[0][1] * d0 + R[1][1] * d1 + R[2][1] * d2 - (r * a - p * c);
    AT(star_dot, 2) = R[0][2] * d0 + R[1][2] * d1 + R[2][2] * d2 - (p * b - q * a);
    AT(star_dot, 3) = d3 - st * d5 - ct * theta_dot * w5;
    AT(star_dot, 4) = cf * d4 + sf * ct * d5 - sf * phi_dot * w4
                      + (cf * ct * phi_dot - sf * st * theta_dot) * w5;
    AT(star_dot, 5) = -sf * d4 + cf * ct * d5 - cf * phi_dot * w4
                      + (-sf * ct * phi_dot - cf * st * theta_dot) * w5;
  }
}

/* J^T z of EulerKinematics.transpose */
void euler_transpose(const double *x13, const double *z, double *out, long m) {
  for (long j = 0; j < m; j++) {
    Rot o = rotation_entries(AT(x13, 3), AT(x13, 4), AT(x13, 5));
    double (*R)[3] = o.r;
    double cf = o.cf, sf = o.sf, ct = o.ct, st = o.st;
    double z0 = AT(z, 0), z1 = AT(z, 1), z2 = AT(z, 2), z3 = AT(z, 3), z4 = AT(z, 4), z5 = AT(z, 5);
    double tt = st / ct;
    AT(out, 0) = R[0][0] * z0 + R[1][0] * z1 + R[2][0] * z2;
    AT(out, 1) = R[0][1] * z0 + R[1][1] * z1 + R[2][1] * z2;
    AT(out, 2) = R[0][2] * z0 + R[1][2] * z1 + R[2][2] * z2;
    AT(out, 3) = z3;
    AT(out, 4) = sf * tt * z3 + cf * z4 + sf / ct * z5;
    AT(out, 5) = cf * tt * z3 - sf * z4 + cf / ct * z5;
  }
}

static void cross(const double a[3], const double b[3], double o[3]) {
  o[0] = a[1] * b[2] - a[2] * b[1];
  o[1] = a[2] * b[0] - a[0] * b[2];
  o[2] = a[0] * b[1] - a[1] * b[0];
}

/* f(x) of ROVModel.drift */
void rov_drift(const double *prm, const double *x13, const double *x46, double *out, long m) {
  const double mass = prm[0], *inertia = prm + 1, *added = prm + 4, excess = prm[10], buoyancy = prm[11];
  const double *centre = prm + 12, *lin_d = prm + 15, *quad_d = prm + 21, *diagonal = prm + 27;
  for (long j = 0; j < m; j++) {
    double nu[6];
    for (int i = 0; i < 6; i++) nu[i] = AT(x46, i);
    double *lin = nu, *ang = nu + 3;
    double a1[3] = {added[0] * nu[0], added[1] * nu[1], added[2] * nu[2]};
    double a2[3] = {added[3] * nu[3], added[4] * nu[4], added[5] * nu[5]};
    double mv[3] = {mass * nu[0], mass * nu[1], mass * nu[2]};
    double iw[3] = {inertia[0] * nu[3], inertia[1] * nu[4], inertia[2] * nu[5]};
    double t1[3], t2[3], t3[3], t4[3], t5[3];
    cross(ang, mv, t1);
    cross(ang, a1, t2);
    cross(ang, iw, t3);
    cross(lin, a1, t4);
    cross(ang, a2, t5);
    double coriolis[6];
    for (int i = 0; i < 3; i++) {
      coriolis[i] = t1[i] + t2[i];
      coriolis[3 + i] = (t3[i] + t4[i]) + t5[i];
    }
    double cf = cos(AT(x13, 3)), sf = sin(AT(x13, 3)), ct = cos(AT(x13, 4)), st = sin(AT(x13, 4));
    double down[3] = {-st, ct * sf, ct * cf};
    double lift[3] = {-buoyancy * down[0], -buoyancy * down[1], -buoyancy * down[2]};
    double restoring[6], moment[3];
    cross(centre, lift, moment);
    for (int i = 0; i < 3; i++) {
      restoring[i] = excess * down[i];
      restoring[3 + i] = moment[i];
    }
    for (int i = 0; i < 6; i++)
      AT(out, i) = (restoring[i] - coriolis[i] - (lin_d[i] * nu[i] + quad_d[i] * fabs(nu[i]) * nu[i]))
                   / diagonal[i];
  }
}
