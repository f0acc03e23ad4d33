/* A batched episode's bookkeeping of one control instant, for flatloops/runner/episode_kernel.py.
 *
 * BatchEpisode.apply and BatchEpisode._step (flatloops/runner/batch.py) while every copy runs:
 * the records of the instant (u, e13, e46, V and the samples count), the cheap bound that rules
 * out a runaway, the input held on each copy's actuators (plus its input bias) and each copy's
 * physics time before the step; after the step, the count of copies MuJoCo reset. The same
 * operations as the NumPy form, each an IEEE subtraction or addition of the same two numbers, so
 * every record and every input is bitwise the NumPy one (-ffp-contract=off); the tests hold them
 * equal. Where a bound fails the caller runs its NumPy form, which decides.
 *
 * The descriptor d (int64) holds the sizes and the addresses, taken once per episode (slots
 * below): the inputs of an instant are copied by the caller into buffers whose addresses are in
 * d; the histories are copies first, (copies, size, width), row-major; CTRL, TIME, QPOS and QVEL
 * are int64 arrays of each copy's addresses in its physics batch (mujoco.batch.Batch.bind views:
 * a copy's row is contiguous), ACT the actuator of each input.
 */
#include <math.h>
#include <stdint.h>

enum {
  COPIES, SIZE, M, N, NS, NQ, NV,        /* copies, samples a history holds, inputs, axes, state width, qpos, qvel */
  U, STAR, V, X13, X46, P,               /* buffers: u (copies, m), x46* (copies, n), V (copies), true x13 and
                                            seen x46 (copies, ns), the reference position (copies, n) */
  HIST_U, HIST_E13, HIST_E46, HIST_V,    /* histories (copies, size, m | n | n), (copies, size) */
  SAMPLES,                               /* samples recorded per copy (int64, copies) */
  BIAS,                                  /* input bias (copies, m), or 0 for none */
  CTRL, TIME, ACT, BEFORE,               /* per copy: ctrl row, time (int64 addresses); act (int64, m); the
                                            time before the step (copies) */
  QPOS, QVEL, QPOS_OUT, QVEL_OUT,        /* per copy: qpos and qvel rows (int64 addresses); their gather */
};

#define PTR(slot) ((double *)(intptr_t)d[slot])
#define ADDR(slot, i) ((double *)(intptr_t)((const int64_t *)(intptr_t)d[slot])[i])

/* The records of instant k; then 1 where every |u| < safe_u and (with has_v) every V < safe_v
 * (NaN fails both), else 0 and nothing more. With hold, the inputs (plus the bias) go on the
 * actuators and each copy's time is kept for episode_resets. */
int64_t episode_record(const int64_t *d, double safe_u, double safe_v, int64_t k, int64_t has_star,
                       int64_t has_v, int64_t hold) {
  const int64_t copies = d[COPIES], size = d[SIZE], m = d[M], n = d[N], ns = d[NS];
  const double *u = PTR(U), *star = PTR(STAR), *v = PTR(V), *x13 = PTR(X13), *x46 = PTR(X46), *p = PTR(P);
  double *hu = PTR(HIST_U), *he13 = PTR(HIST_E13), *he46 = PTR(HIST_E46), *hv = PTR(HIST_V);
  int64_t *samples = (int64_t *)(intptr_t)d[SAMPLES];
  for (int64_t i = 0; i < copies; i++) {
    double *ru = hu + (i * size + k) * m, *r13 = he13 + (i * size + k) * n;
    for (int64_t j = 0; j < m; j++) ru[j] = u[i * m + j];
    for (int64_t j = 0; j < n; j++) r13[j] = x13[i * ns + j] - p[i * n + j];
    if (has_star) {
      double *r46 = he46 + (i * size + k) * n;
      for (int64_t j = 0; j < n; j++) r46[j] = x46[i * ns + j] - star[i * n + j];
    }
    if (has_v) hv[i * size + k] = v[i];
    samples[i] = k + 1;
  }
  for (int64_t j = 0; j < copies * m; j++)
    if (!(fabs(u[j]) < safe_u)) return 0;
  if (has_v)
    for (int64_t i = 0; i < copies; i++)
      if (!(v[i] < safe_v)) return 0;
  if (!hold) return 1;
  const double *bias = PTR(BIAS);
  const int64_t *act = (const int64_t *)(intptr_t)d[ACT];
  double *before = PTR(BEFORE);
  for (int64_t i = 0; i < copies; i++) {
    double *ctrl = ADDR(CTRL, i);
    if (bias)
      for (int64_t j = 0; j < m; j++) ctrl[act[j]] = u[i * m + j] + bias[i * m + j];
    else
      for (int64_t j = 0; j < m; j++) ctrl[act[j]] = u[i * m + j];
    before[i] = *ADDR(TIME, i);
  }
  return 1;
}

/* How many copies' time is not past the one episode_record kept: MuJoCo reset them. */
int64_t episode_resets(const int64_t *d) {
  const double *before = PTR(BEFORE);
  int64_t count = 0;
  for (int64_t i = 0; i < d[COPIES]; i++) count += *ADDR(TIME, i) <= before[i];
  return count;
}

/* Every copy's qpos and qvel rows into QPOS_OUT (copies, nq) and QVEL_OUT (copies, nv). */
void episode_gather(const int64_t *d) {
  const int64_t nq = d[NQ], nv = d[NV];
  double *qpos = PTR(QPOS_OUT), *qvel = PTR(QVEL_OUT);
  for (int64_t i = 0; i < d[COPIES]; i++) {
    const double *q = ADDR(QPOS, i), *v = ADDR(QVEL, i);
    for (int64_t j = 0; j < nq; j++) qpos[i * nq + j] = q[j];
    for (int64_t j = 0; j < nv; j++) qvel[i * nv + j] = v[j];
  }
}

