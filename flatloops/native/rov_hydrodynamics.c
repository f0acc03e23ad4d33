/* The BlueROV2's six-degree-of-freedom hydrodynamics as a MuJoCo passive-force callback in C: the
 * same arithmetic, operation for operation, as flatloops/plants/rov_hydrodynamics.py
 * (ROVHydrodynamics.generalized_force), the reference implementation; the tests hold the two to
 * be bitwise equal. Compiled with -ffp-contract=off (no fused multiply-add).
 *
 * A model opts in through its custom numeric field "flatloops_rov", which carries every index
 * and constant (layout below, written by flatloops/plants/native_rov.py); a model without it, or
 * with another layout version, gets nothing. It calls no MuJoCo function. */

#include <math.h>
#include <string.h>

#include <mujoco/mjdata.h>
#include <mujoco/mjmodel.h>

#include "field.h"

#define FIELD "flatloops_rov"
#define LAYOUT 1.0
#define NT 8

enum {
  K_LAYOUT, K_QPOS, K_DOF,
  K_ACT, K_LO = K_ACT + NT, K_HI = K_LO + NT,
  K_MASS = K_HI + NT, K_INERTIA, K_ADDED = K_INERTIA + 3, K_LIN = K_ADDED + 6,
  K_QUAD = K_LIN + 6, K_WEIGHT = K_QUAD + 6, K_BUOYANCY, K_RB, K_DIAG = K_RB + 3,
  K_GRAVITY = K_DIAG + 6, K_B = K_GRAVITY + 3, K_CURRENT = K_B + 6 * NT,
  K_WAVES = K_CURRENT + 3, K_WAVE_AMP, K_WAVE_PERIOD = K_WAVE_AMP + 6, K_WAVE_PHASE = K_WAVE_PERIOD + 6,
  K_FAIL = K_WAVE_PHASE + 6, /* 0: none, else the failed thruster 1..8 */
  K_FAIL_TIME,
  K_SIZE
};

int flatloops_rov_size(void) { return K_SIZE; }

static double clip(double x, double lo, double hi) { /* Python's min(max(x, lo), hi) */
  double y = lo > x ? lo : x;
  return hi < y ? hi : y;
}

static void cross(const double *a, const double *b, double *out) {
  out[0] = a[1] * b[2] - a[2] * b[1];
  out[1] = a[2] * b[0] - a[0] * b[2];
  out[2] = a[0] * b[1] - a[1] * b[0];
}

static void thrust(const mjtNum *B, const double *f, double *tau) {
  for (int row = 0; row < 6; ++row) {
    double total = 0.0;
    for (int i = 0; i < NT; ++i) total += B[row * NT + i] * f[i];
    tau[row] = total;
  }
}

void flatloops_rov(const mjModel *m, mjData *d) {
  const mjtNum *k = flatloops_field(m, FIELD, K_SIZE, LAYOUT);
  if (!k) return;
  const mjtNum *qpos = d->qpos + (int)k[K_QPOS], *qvel = d->qvel + (int)k[K_DOF];
  double time = d->time;
  double applied[NT], delivered[NT];
  for (int i = 0; i < NT; ++i) {
    applied[i] = clip(d->ctrl[(int)k[K_ACT + i]], k[K_LO + i], k[K_HI + i]);
    delivered[i] = applied[i];
  }
  if (k[K_FAIL] != 0.0 && time >= k[K_FAIL_TIME]) delivered[(int)k[K_FAIL] - 1] = 0.0;

  double mass = k[K_MASS], weight = k[K_WEIGHT], buoyancy = k[K_BUOYANCY];
  const mjtNum *inertia = k + K_INERTIA, *added = k + K_ADDED, *lin = k + K_LIN, *quad = k + K_QUAD;
  const mjtNum *diag = k + K_DIAG, *B = k + K_B, *c = k + K_CURRENT, *g = k + K_GRAVITY;
  double rb[3] = {k[K_RB], k[K_RB + 1], k[K_RB + 2]};

  /* rotation (rows) of the normalised quaternion */
  double qw = qpos[3], qx = qpos[4], qy = qpos[5], qz = qpos[6];
  double norm = sqrt(qw * qw + qx * qx + qy * qy + qz * qz);
  qw = qw / norm; qx = qx / norm; qy = qy / norm; qz = qz / norm;
  double R[3][3] = {
      {1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)},
      {2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)},
      {2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)}};
  double v[3], vc[3], vr[3], w[3] = {qvel[3], qvel[4], qvel[5]};
  for (int i = 0; i < 3; ++i) {
    v[i] = R[0][i] * qvel[0] + R[1][i] * qvel[1] + R[2][i] * qvel[2];
    vc[i] = R[0][i] * c[0] + R[1][i] * c[1] + R[2][i] * c[2];
  }
  for (int i = 0; i < 3; ++i) vr[i] = v[i] - vc[i];

  double tau[6];
  thrust(B, delivered, tau);
  if (k[K_WAVES] != 0.0) {
    double e[6];
    for (int i = 0; i < 6; ++i)
      e[i] = k[K_WAVE_AMP + i] * sin(2 * M_PI * time / k[K_WAVE_PERIOD + i] + k[K_WAVE_PHASE + i]);
    for (int i = 0; i < 3; ++i) {
      tau[i] += R[0][i] * e[0] + R[1][i] * e[1] + R[2][i] * e[2];
      tau[3 + i] += e[3 + i];
    }
  }
  double fg[3] = {R[2][0] * weight, R[2][1] * weight, R[2][2] * weight};
  double fb[3] = {-R[2][0] * buoyancy, -R[2][1] * buoyancy, -R[2][2] * buoyancy};
  double mb[3];
  cross(rb, fb, mb);
  double Iw[3] = {inertia[0] * w[0], inertia[1] * w[1], inertia[2] * w[2]};
  double mv[3] = {mass * v[0], mass * v[1], mass * v[2]};
  double crb_f[3], crb_m[3], ca_f[3], ca_m1[3], ca_m2[3], dvc[3];
  cross(w, mv, crb_f);
  cross(w, Iw, crb_m);
  double a1[3] = {added[0] * vr[0], added[1] * vr[1], added[2] * vr[2]};
  double a2[3] = {added[3] * w[0], added[4] * w[1], added[5] * w[2]};
  cross(w, a1, ca_f);
  cross(vr, a1, ca_m1);
  cross(w, a2, ca_m2);
  double nur[6] = {vr[0], vr[1], vr[2], w[0], w[1], w[2]};
  double damping[6];
  for (int i = 0; i < 6; ++i) damping[i] = lin[i] * nur[i] + quad[i] * fabs(nur[i]) * nur[i];
  cross(vc, w, dvc);
  double nu_dot[6];
  for (int i = 0; i < 3; ++i)
    nu_dot[i] = (tau[i] - crb_f[i] - ca_f[i] - damping[i] + fg[i] + fb[i] + added[i] * dvc[i]) / diag[i];
  for (int i = 0; i < 3; ++i)
    nu_dot[3 + i] = (tau[3 + i] - crb_m[i] - ca_m1[i] - ca_m2[i] - damping[3 + i] + mb[i]) / diag[3 + i];

  /* the force that gives MuJoCo's rigid body that acceleration, less what its motors apply */
  double tau_applied[6], wv[3], body[3], gyro[3];
  thrust(B, applied, tau_applied);
  cross(w, v, wv);
  for (int i = 0; i < 3; ++i) body[i] = mass * (nu_dot[i] + wv[i]) - tau_applied[i];
  cross(w, Iw, gyro);
  mjtNum *passive = d->qfrc_passive + (int)k[K_DOF];
  for (int i = 0; i < 3; ++i)
    passive[i] += R[i][0] * body[0] + R[i][1] * body[1] + R[i][2] * body[2] - mass * g[i];
  for (int i = 0; i < 3; ++i) passive[3 + i] += inertia[i] * nu_dot[3 + i] + gyro[i] - tau_applied[3 + i];
}
