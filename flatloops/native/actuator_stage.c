/* The actuator stages of flatloops/plants/actuators.py in C: the same arithmetic, operation for
 * operation, as their NumPy forms there (the reference; the tests hold the two bitwise equal on
 * random commands, rows and states). Compiled with -ffp-contract=off (no fused multiply-add).
 *
 * Each call is one control instant of k active copies: u (k x m commands, row-major), last (the
 * state of every copy, copies x width), rows (k copy numbers, or NULL: row r is copy r), out
 * (k x the applied inputs). With settle != 0 the state of the given copies is first set to what
 * a long-held u gives (the stage's first instant). */

#include <math.h>
#include <stddef.h>

/* np.minimum(np.maximum(x, lo), hi): NaN propagates, as in NumPy */
static double clip(double x, double lo, double hi) {
  double y = (x != x || x > lo) ? x : lo;
  return (y != y || y < hi) ? y : hi;
}

static size_t row_of(const long long *rows, int r) { return rows ? (size_t)rows[r] : (size_t)r; }

void flatloops_stage_lag(int k, int m, const double *u, double *last, const long long *rows,
                         const double *limits, double a, int settle, double *out) {
  for (int r = 0; r < k; ++r) {
    double *s = last + row_of(rows, r) * m;
    for (int i = 0; i < m; ++i) {
      double c = clip(u[r * m + i], -limits[i], limits[i]);
      if (settle) s[i] = c;
      double y = s[i] + a * (c - s[i]);
      out[r * m + i] = y;
      s[i] = y;
    }
  }
}

void flatloops_stage_franka(int k, int m, const double *u, double *last, const long long *rows,
                            const double *limits, double gain, double keep, double step, int settle,
                            double *out) {
  for (int r = 0; r < k; ++r) {
    double *s = last + row_of(rows, r) * m;
    for (int i = 0; i < m; ++i) {
      double x = u[r * m + i];
      if (settle) s[i] = clip(x, -limits[i], limits[i]);
      double filtered = gain * x + keep * s[i];
      double limited = s[i] + clip(filtered - s[i], -step, step);
      double y = clip(limited, -limits[i], limits[i]);
      out[r * m + i] = y;
      s[i] = y;
    }
  }
}

/* np.interp(x, xp, fp) for increasing xp (numpy's arr_interp: the last j with xp[j] <= x, the
 * slope form, the end values outside) */
static double interp(double x, const double *xp, const double *fp, int n) {
  if (x != x) return x;
  if (x > xp[n - 1]) return fp[n - 1];
  if (x < xp[0]) return fp[0];
  int lo = 0, hi = n;
  while (lo < hi) {
    int mid = lo + ((hi - lo) >> 1);
    if (x >= xp[mid]) lo = mid + 1; else hi = mid;
  }
  int j = lo - 1;
  if (j == n - 1 || xp[j] == x) return fp[j];
  double slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]);
  double y = slope * (x - xp[j]) + fp[j];
  if (y != y) {
    y = slope * (x - xp[j + 1]) + fp[j + 1];
    if (y != y && fp[j] == fp[j + 1]) y = fp[j];
  }
  return y;
}

/* the T200's target thrust for thrust f: the nominal command (the 16 V inverse, rounded to the
 * resolution) and the curve at it */
static double target(double f, const double *fwd_x, const double *fwd_y, int n_fwd, const double *rev_x,
                     const double *rev_y, int n_rev, const double *pwm, const double *curve, int n_curve,
                     double neutral, double resolution) {
  double fwd = interp(f, fwd_x, fwd_y, n_fwd);
  double rev = interp(-f, rev_x, rev_y, n_rev);
  double exact = f > 0 ? fwd : (f < 0 ? rev : neutral);
  double command = neutral + resolution * nearbyint((exact - neutral) / resolution);
  return interp(command, pwm, curve, n_curve);
}

void flatloops_stage_t200(int k, int n_in, int n_thr, const double *u, double *last, const long long *rows,
                          const double *split, const double *b, const double *fwd_x, const double *fwd_y,
                          int n_fwd, const double *rev_x, const double *rev_y, int n_rev, const double *pwm,
                          const double *curve, int n_curve, double neutral, double resolution, double a,
                          int settle, double *out) {
  double thrust[16], y[16];
  for (int r = 0; r < k; ++r) {
    const double *ur = u + r * n_in;
    double *s = last + row_of(rows, r) * n_thr;
    for (int t = 0; t < n_thr; ++t) {
      double f;
      if (split) { /* the products, summed left to right from the first */
        f = split[t * n_in] * ur[0];
        for (int j = 1; j < n_in; ++j) f = f + split[t * n_in + j] * ur[j];
      } else {
        f = ur[t];
      }
      thrust[t] = target(f, fwd_x, fwd_y, n_fwd, rev_x, rev_y, n_rev, pwm, curve, n_curve, neutral,
                         resolution);
    }
    for (int t = 0; t < n_thr; ++t) {
      if (settle) s[t] = thrust[t];
      y[t] = s[t] + a * (thrust[t] - s[t]);
      s[t] = y[t];
    }
    if (b) {
      for (int i = 0; i < n_in; ++i) {
        double acc = b[i * n_thr] * y[0];
        for (int t = 1; t < n_thr; ++t) acc = acc + b[i * n_thr + t] * y[t];
        out[r * n_in + i] = acc;
      }
    } else {
      for (int t = 0; t < n_thr; ++t) out[r * n_thr + t] = y[t];
    }
  }
}
