/* The AUV's hydrodynamics as a MuJoCo passive-force callback in C: the same arithmetic, operation
 * for operation, as flatloops/plants/hydrodynamics.py (Hydrodynamics.__call__ and
 * generalized_force), which is the reference implementation; the tests hold the two to be
 * bitwise equal. Compiled with -ffp-contract=off (no fused multiply-add).
 *
 * A model opts in through its custom numeric field "flatloops_hydrodynamics", which carries every
 * index and constant (layout below, written by flatloops/plants/native_hydrodynamics.py); a model
 * without it, or with another layout version, gets nothing. It calls no MuJoCo function, so it
 * needs MuJoCo's headers only (the Python package ships them). */

#include <math.h>
#include <string.h>

#include <mujoco/mjdata.h>
#include <mujoco/mjmodel.h>

#include "field.h"

#define FIELD "flatloops_hydrodynamics"
#define LAYOUT 1.0

enum {
  K_LAYOUT, K_DOF_X, K_DOF_Y, K_DOF_Z, K_DOF_PSI, K_QPOS_Z, K_QPOS_PSI,
  K_ACT_U, K_ACT_V, K_ACT_R,
  K_CLIPPED, K_LO_U, K_HI_U, K_LO_V, K_HI_V, K_LO_R, K_HI_R, /* +-inf where unlimited */
  K_MU, K_MV, K_MR, K_XU, K_YV, K_NR, K_DU, K_DV, K_DR, K_M, K_IZ, K_WEIGHT, K_LIFT, K_HEIGHT,
  K_ZW, K_ZWW, K_MHEAVE,
  K_CURRENT_X, K_CURRENT_Y,
  K_EXTERNAL, /* 1: the sinusoids below, 0: none */
  K_EXT_AMP, K_EXT_PERIOD = K_EXT_AMP + 3, K_EXT_COSINE = K_EXT_PERIOD + 3,
  K_SIZE = K_EXT_COSINE + 3
};

/* the size of the layout, for the Python side to check against */
int flatloops_hydrodynamics_size(void) { return K_SIZE; }

static double clip(double x, double lo, double hi) { /* Python's min(max(x, lo), hi) */
  double y = lo > x ? lo : x;
  return hi < y ? hi : y;
}

void flatloops_hydrodynamics(const mjModel *m, mjData *d) {
  const mjtNum *k = flatloops_field(m, FIELD, K_SIZE, LAYOUT);
  if (!k) return;
  int ix = (int)k[K_DOF_X], iy = (int)k[K_DOF_Y], iz = (int)k[K_DOF_Z], ipsi = (int)k[K_DOF_PSI];
  double qpos_heave = d->qpos[(int)k[K_QPOS_Z]], psi = d->qpos[(int)k[K_QPOS_PSI]];
  double xd = d->qvel[ix], yd = d->qvel[iy], zd = d->qvel[iz], r = d->qvel[ipsi];
  double fu = d->ctrl[(int)k[K_ACT_U]], fv = d->ctrl[(int)k[K_ACT_V]], fr = d->ctrl[(int)k[K_ACT_R]];
  if (k[K_CLIPPED] != 0.0) {
    fu = clip(fu, k[K_LO_U], k[K_HI_U]);
    fv = clip(fv, k[K_LO_V], k[K_HI_V]);
    fr = clip(fr, k[K_LO_R], k[K_HI_R]);
  }
  double extra[3] = {0.0, 0.0, 0.0};
  if (k[K_EXTERNAL] != 0.0)
    for (int i = 0; i < 3; ++i) {
      double phase = 2 * M_PI * d->time / k[K_EXT_PERIOD + i];
      extra[i] = k[K_EXT_AMP + i] * (k[K_EXT_COSINE + i] != 0.0 ? cos(phase) : sin(phase));
    }
  double current[2] = {k[K_CURRENT_X], k[K_CURRENT_Y]};
  double mu = k[K_MU], mv = k[K_MV], mr = k[K_MR], xu = k[K_XU], yv = k[K_YV], nr = k[K_NR];
  double du_ = k[K_DU], dv_ = k[K_DV], dr_ = k[K_DR], mass = k[K_M], izz = k[K_IZ];
  double weight = k[K_WEIGHT], lift_full = k[K_LIFT], height = k[K_HEIGHT];
  double zw = k[K_ZW], zww = k[K_ZWW], m_heave = k[K_MHEAVE];

  double c = cos(psi), s = sin(psi);
  double u = c * xd + s * yd, v = -s * xd + c * yd;
  double ur = u - (c * current[0] + s * current[1]), vr = v - (-s * current[0] + c * current[1]);
  double eu = c * extra[0] + s * extra[1], ev = -s * extra[0] + c * extra[1];
  double du = (mv * v * r - xu * ur - du_ * ur * fabs(ur) + fu + eu) / mu;
  double dv = (-mu * u * r - yv * vr - dv_ * vr * fabs(vr) + fv + ev) / mv;
  double dr = ((mu - mv) * u * v - nr * r - dr_ * r * fabs(r) + fr + extra[2]) / mr;
  double pu = mass * (du - v * r) - fu, pv = mass * (dv + u * r) - fv;
  double lift = lift_full * clip(0.5 - qpos_heave / height, 0.0, 1.0);
  double dw = (lift - weight - zw * zd - zww * zd * fabs(zd)) / m_heave;
  d->qfrc_passive[ix] += c * pu - s * pv;
  d->qfrc_passive[iy] += s * pu + c * pv;
  d->qfrc_passive[iz] += mass * dw + weight;
  d->qfrc_passive[ipsi] += izz * dr - fr;
}
