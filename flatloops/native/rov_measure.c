/* The ROV plant's measurement of many copies, for flatloops/plants/compiled_measure.py.
 *
 * ROVPlant._state (flatloops/plants/rov.py), with euler_from_quaternion and rotation_entries
 * (flatloops/method/attitude.py), written operation for operation in the same order, so that with
 * -ffp-contract=off (no fused multiply-add) every value is bitwise the Python one: IEEE +, -, *,
 * / and sqrt are correctly rounded either way; atan2, asin, cos and sin are the C library's,
 * which math.atan2, math.asin, math.cos and math.sin call too; Python's max(-1.0, y) is y only
 * where y > -1.0 (so -1.0 for NaN) and min(1.0, m) is m only where m < 1.0. -a * b is (-a) * b
 * in both. The tests hold them bitwise equal.
 *
 * qpos (m, nq) and qvel (m, nv) are row-major, one row per copy (as mujoco.batch.Batch binds
 * them); the free joint's 7 positions start at q, its 6 velocities at v. eta and nu are
 * row-major (m, 6): (x, y, z, phi, theta, psi) and the body-frame (u, v, w, p, q, r).
 * Returns 0, or 1 + the first copy whose quaternion is zero (Python divides by its norm and
 * raises there: the caller runs the Python form, which does).
 */
#include <math.h>

long rov_measure(const double *qpos, const double *qvel, long q, long v, long nq, long nv,
                 double *eta, double *nu, long m) {
  for (long j = 0; j < m; j++) {
    const double *p = qpos + j * nq + q, *w = qvel + j * nv + v;
    double qw = p[3], qx = p[4], qy = p[5], qz = p[6];
    double norm = sqrt(qw * qw + qx * qx + qy * qy + qz * qz);
    if (norm == 0.0) return j + 1;
    qw = qw / norm, qx = qx / norm, qy = qy / norm, qz = qz / norm;
    double phi = atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy));
    double y = 2.0 * (qw * qy - qz * qx);
    double lower = y > -1.0 ? y : -1.0;
    double theta = asin(lower < 1.0 ? lower : 1.0);
    double psi = atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz));
    double cf = cos(phi), sf = sin(phi), ct = cos(theta), st = sin(theta), cp = cos(psi), sp = sin(psi);
    double r00 = cp * ct, r10 = sp * ct, r20 = -st;
    double r01 = -sp * cf + cp * st * sf, r11 = cp * cf + sf * st * sp, r21 = ct * sf;
    double r02 = sp * sf + cp * cf * st, r12 = -cp * sf + st * sp * cf, r22 = ct * cf;
    double vx = w[0], vy = w[1], vz = w[2];
    double *e = eta + 6 * j, *n = nu + 6 * j;
    e[0] = p[0], e[1] = p[1], e[2] = p[2], e[3] = phi, e[4] = theta, e[5] = psi;
    n[0] = r00 * vx + r10 * vy + r20 * vz;
    n[1] = r01 * vx + r11 * vy + r21 * vz;
    n[2] = r02 * vx + r12 * vy + r22 * vz;
    n[3] = w[3], n[4] = w[4], n[5] = w[5];
  }
  return 0;
}
