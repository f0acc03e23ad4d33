/* Gaz et al.'s sigmoid joint friction as a MuJoCo passive-force callback in C: the same
 * arithmetic, operation for operation, as flatloops/plants/friction.py (SigmoidFriction.torque),
 * the reference implementation; the tests hold the two to be bitwise equal. Compiled with
 * -ffp-contract=off (no fused multiply-add).
 *
 * A model opts in through its custom numeric field "flatloops_friction" (layout below, written
 * by flatloops/plants/friction.py); a model without it, or with another layout version, gets
 * nothing. For each listed dof i, with qd its velocity [rad/s]:
 *   tau_f = phi1 / (1 + exp(-phi2 (qd + phi3))) - phi1 / (1 + exp(-phi2 phi3))   [N m]
 * is the torque friction takes: qfrc_passive[i] -= tau_f. The second term (the offset that makes
 * tau_f(0) = 0) is stored precomputed. It calls no MuJoCo function. */

#include <math.h>
#include <string.h>

#include <mujoco/mjdata.h>
#include <mujoco/mjmodel.h>

#include "field.h"

#define FIELD "flatloops_friction"
#define LAYOUT 1.0
#define MAX_DOFS 16

/* [LAYOUT, n, then per dof: index, phi1, phi2, phi3, offset] */
enum { K_LAYOUT, K_COUNT, K_DOFS, PER_DOF = 5, K_SIZE = K_DOFS + PER_DOF * MAX_DOFS };

int flatloops_friction_size(void) { return K_SIZE; }

void flatloops_friction(const mjModel *m, mjData *d) {
  const mjtNum *k = flatloops_field(m, FIELD, K_SIZE, LAYOUT);
  if (!k) return;
  int n = (int)k[K_COUNT];
  for (int j = 0; j < n && j < MAX_DOFS; ++j) {
    const mjtNum *p = k + K_DOFS + PER_DOF * j;
    int i = (int)p[0];
    double phi1 = p[1], phi2 = p[2], phi3 = p[3], offset = p[4];
    double tau = phi1 / (1.0 + exp(-phi2 * (d->qvel[i] + phi3))) - offset;
    d->qfrc_passive[i] -= tau;
  }
}
