/* The AUV plant's measurement of many copies, for flatloops/plants/compiled_measure.py.
 *
 * AUVPlant.measure_rows (flatloops/plants/auv.py) written operation for operation in the same
 * order, so that with -ffp-contract=off (no fused multiply-add) every value is bitwise the NumPy
 * one: the heading's cos and sin are the C library's, which math.cos and math.sin (the NumPy
 * form's cos_sin) call too; -s * xd is (-s) * xd there as here. The tests hold them bitwise equal.
 *
 * qpos (m, nq) and qvel (m, nv) are row-major, one row per copy (as mujoco.batch.Batch binds
 * them); qx, qy, qyaw are the qpos addresses of x, y and yaw, vx, vy, vyaw their qvel addresses.
 * x13 and x46 are row-major (m, 3): (x, y, psi) and the body-frame (u, v, r). Returns 0 (the
 * ROV's kernel, rov_measure.c, may decline a copy; this one never does).
 */
#include <math.h>

long planar_measure(const double *qpos, const double *qvel, long qx, long qy, long qyaw, long vx,
                    long vy, long vyaw, long nq, long nv, double *x13, double *x46, long m) {
  for (long j = 0; j < m; j++) {
    const double *q = qpos + j * nq, *v = qvel + j * nv;
    double psi = q[qyaw], c = cos(psi), s = sin(psi);
    double xd = v[vx], yd = v[vy];
    x13[3 * j] = q[qx];
    x13[3 * j + 1] = q[qy];
    x13[3 * j + 2] = psi;
    x46[3 * j] = c * xd + s * yd;
    x46[3 * j + 1] = -s * xd + c * yd;
    x46[3 * j + 2] = v[vyaw];
  }
  return 0;
}
