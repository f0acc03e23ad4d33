r"""Metrics of a run, as a benchmark reports them.

Definitions (``Run`` samples at the control instants :math:`t_k`, period :math:`T`):

- steady part: :math:`t_k \\ge` ``steady_after`` (default :data:`STEADY_AFTER` = 3 s, fifteen
  time constants of the default :math:`k_1 = 5`/s, so the start-up transient is gone);
- ``rms_e13`` [rad], ``rms_e46`` [rad/s]: root mean square over the steady part, over all axes;
- ``max_e13``, ``max_e46``: largest :math:`|e_i(t_k)|` over the steady part and all axes;
- ``settling_time`` [s]: the first :math:`t_k` after which :math:`\\|e_{13}\\|_\\infty` stays
  within :data:`SETTLING_BAND` (2 %) of :math:`\\|e_{13}(0)\\|_\\infty`, and ``settled``:
  whether that happened within the run. A run that **never settled** has ``settled`` False and
  ``settling_time`` None ("never settled" in tables); a metric **not given** (a run with no
  samples, as when the controller raised at t = 0) has both None ("n/a"): the two are never
  the same value, in JSON, tables, DataFrames or Gymnasium's ``info``;
- ``peak_u`` [N m per axis]: :math:`\\max_k |u_i(t_k)|` over the whole run;
- ``effort`` [N^2 m^2 s]: :math:`\\int |u|^2 dt`, exact under the zero-order hold,
  :math:`\\sum_k |u_k|^2 T` over the applied inputs;
- ``tv_u`` [N m/s or N/s]: the total variation of the input per second over the steady part,
  :math:`\\sum_k \\|u_{k+1} - u_k\\|_1 / (t_{last} - t_{first})` (chattering: a smooth law
  at the reference's own bandwidth gives a small value, switching gives ~ 2 ``|u|`` per period);
- ``saturated``: the fraction of applied inputs with some axis at or beyond its actuator limit
  (``Run.u_limits``; 0 where the actuators are unlimited);
- ``bias_e13`` [rad or m]: :math:`\\|\\overline{e_{13}}\\|_2`, the norm of the mean error over
  the steady part: the steady-state error a constant disturbance leaves (``bias`` scenario),
  which integral action and a disturbance estimate remove, while a periodic error averages out;
- ``final_V``: V at the last sample;
- ``V_floor``: the largest V over the steady part. With a moving reference the sampled loop
  cannot hold V at 0: the zero-order hold delays the input by T/2 on average, which leaves a
  periodic error of order :math:`T \dddot x^d / (2 k_1 k_2)` and a V that hovers at this floor;
- ``V_monotone``: V is non-increasing, to round-off (:data:`V_ROUNDOFF` x V(0)), from t = 0
  until it first comes within :data:`FLOOR_BAND` (2x) of ``V_floor``, where the hold's periodic
  error takes over (checked over the whole run when V never falls below V(0),
  as in a diverging run): the Lyapunov decrease of Eq. 46, checked on the sampled
  plant; ``V_max_rise``: the largest rise of V between two samples of that stretch, relative to
  V(0) (0 when V only fell).

Under the ``sensing`` scenario every metric above is still of the plant's true state (never of
the estimate the controller received); a row adds ``est_rms_e13`` and ``est_rms_e46``, the rms
over the steady part and all entries of the estimation error (estimate - truth) on x13 and x46
(0 with ``truth``).

A run with no samples at all (its controller failed at t = 0) has every metric None but
``steady_after``, ``duration`` (the time of the failure) and ``status``.

A run with no steady part (shorter than ``steady_after``, or ended before it) has no steady
metrics: ``rms_e13``, ``max_e13``, ``rms_e46``, ``max_e46`` and ``V_floor`` are None ("no
steady part" in tables), and ``--check`` fails on them. ``duration`` is the simulated time the
run reached: its last sample, or the time of its failure.

Diagnostics a controller did not give are absent, never invented: without a virtual control
:math:`x_{46}^*` the ``e46`` metrics are None, without a Lyapunov value the ``V`` metrics are
None (``null`` in JSON, ``n/a`` in tables).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np

from flatloops.runner.sim import Run

STEADY_AFTER = 3.0  #: the default start of the steady part [s]
SETTLING_BAND = 0.02  #: the settling band, a fraction of the initial error
V_ROUNDOFF = 1e-12  #: a rise of V below this times V(0) is round-off
FLOOR_BAND = 2.0  #: V counts as at its floor within this factor of it


@dataclass(frozen=True)
class Metrics:
    rms_e13: float | None
    max_e13: float | None
    rms_e46: float | None
    max_e46: float | None
    settling_time: float | None
    peak_u: tuple[float, ...] | None
    effort: float | None
    tv_u: float | None
    saturated: float | None
    bias_e13: float | None
    final_V: float | None
    V_floor: float | None
    V_monotone: bool | None
    V_max_rise: float | None
    steady_after: float
    duration: float
    status: str
    settled: bool | None = None
    #: under sensing: the estimator's rms error on x13 and x46 over the steady part (else absent)
    est_rms_e13: float | None = None
    est_rms_e46: float | None = None
    estimated: bool = False  #: whether the run had an estimator (its two errors are then reported)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["peak_u"] = None if self.peak_u is None else list(self.peak_u)
        if not d.pop("estimated"):
            del d["est_rms_e13"], d["est_rms_e46"]
        return d


def settling_time(t: np.ndarray, e13: np.ndarray, band: float = SETTLING_BAND) -> float | None:
    """First time after which :math:`\\|e_{13}\\|_\\infty \\le` band x its initial value [s]
    (None when the error never settles within the run)."""
    norm = np.abs(e13).max(axis=1)
    outside = np.nonzero(norm > band * norm[0])[0]
    if len(outside) == 0:
        return float(t[0])
    last = outside[-1]
    return float(t[last + 1]) if last + 1 < len(t) else None


def axis_rms(run: Run, steady_after: float = STEADY_AFTER) -> np.ndarray | None:
    """Each state's rms error over the steady part (as ``rms_e13``, ``rms_e46`` take it, axis by
    axis): e13's axes, then e46's; None when the run has no steady part."""
    steady = run.t >= steady_after - 1e-12
    if not steady.any():
        return None
    return np.sqrt(np.mean(np.hstack([run.e13, run.e46])[steady] ** 2, axis=0))


def total_variation(t: np.ndarray, u: np.ndarray) -> float | None:
    """:math:`\\sum_k \\|u_{k+1} - u_k\\|_1` per second over the samples ``(t, u)`` (None with
    fewer than two)."""
    if len(t) < 2:
        return None
    return float(np.abs(np.diff(u, axis=0)).sum() / (t[-1] - t[0]))


def saturated_fraction(u: np.ndarray, limits: np.ndarray | None) -> float:
    """The fraction of the rows of ``u`` with some :math:`|u_i| \\ge` ``limits[i]``."""
    if limits is None or not np.isfinite(limits).any() or len(u) == 0:
        return 0.0
    return float(np.mean(np.any(np.abs(u) >= limits * (1.0 - 1e-12), axis=1)))


def compute_metrics(run: Run, steady_after: float = STEADY_AFTER) -> Metrics:
    """The :class:`Metrics` of ``run`` (see the module docstring for each definition)."""
    duration = float(run.failure.t) if run.failure is not None else float(run.t[-1]) if len(run.t) else 0.0
    if len(run.t) == 0:  # nothing was sampled: nothing to measure
        nothing = dict.fromkeys(f.name for f in fields(Metrics))
        return Metrics(**{**nothing, "steady_after": float(steady_after), "duration": duration,
                          "status": run.status})
    settle = settling_time(run.t, run.e13)
    steady = run.t >= steady_after - 1e-12
    has_steady = bool(steady.any())  # not when the run is shorter, or ended before
    e13, e46 = run.e13[steady], run.e46[steady]
    applied = run.u[:-1] if len(run.u) > 1 else run.u
    has_e46 = has_steady and not np.isnan(run.e46).all()
    has_v = not np.isnan(run.lyapunov).all()
    lyapunov = _lyapunov_metrics(run.lyapunov, steady if has_steady else None) if has_v else {}
    return Metrics(
        rms_e13=float(np.sqrt(np.mean(e13**2))) if has_steady else None,
        max_e13=float(np.abs(e13).max()) if has_steady else None,
        rms_e46=float(np.sqrt(np.mean(e46**2))) if has_e46 else None,
        max_e46=float(np.abs(e46).max()) if has_e46 else None,
        settling_time=settle,
        peak_u=tuple(float(x) for x in np.abs(run.u).max(axis=0)),
        effort=float(np.sum(applied**2) * run.period),
        tv_u=total_variation(run.t[steady], run.u[steady]) if has_steady else None,
        saturated=saturated_fraction(applied, run.u_limits),
        bias_e13=float(np.linalg.norm(e13.mean(axis=0))) if has_steady else None,
        final_V=lyapunov.get("final_V"),
        V_floor=lyapunov.get("V_floor"),
        V_monotone=lyapunov.get("V_monotone"),
        V_max_rise=lyapunov.get("V_max_rise"),
        steady_after=float(steady_after),
        duration=duration,
        status=run.status,
        settled=settle is not None,
        **_estimation(run, steady, has_steady),
    )


def _estimation(run: Run, steady: np.ndarray, has_steady: bool) -> dict:
    """The estimation error's rms over the steady part (``est_rms_e13``, ``est_rms_e46``), for a
    run with an estimator."""
    if run.est_e13 is None:
        return {}
    out = {"estimated": True}
    for name, error in (("est_rms_e13", run.est_e13), ("est_rms_e46", run.est_e46)):
        part = error[steady] if has_steady else error[:0]
        out[name] = float(np.sqrt(np.mean(part**2))) if len(part) and np.isfinite(part).all() else None
    return out


def _lyapunov_metrics(lyap: np.ndarray, steady: np.ndarray | None) -> dict:
    """``final_V``, ``V_floor``, ``V_monotone``, ``V_max_rise`` of the V samples ``lyap``
    (``steady``: the steady samples, None when there are none: then no floor, and V is checked
    over the whole run)."""
    if steady is None:
        rises = np.diff(lyap) / lyap[0] if lyap[0] > 0 else np.zeros(0)
        max_rise = max(float(rises.max()), 0.0) if rises.size else 0.0
        return {"final_V": float(lyap[-1]), "V_floor": None, "V_monotone": bool(max_rise <= V_ROUNDOFF),
                "V_max_rise": max_rise}
    v_floor = float(lyap[steady].max())
    # first sample at or below the floor; a V that never fell below V(0) is checked throughout
    band = FLOOR_BAND * v_floor
    reach = int(np.argmax(lyap <= band)) if band < lyap[0] else len(lyap) - 1
    rises = np.diff(lyap[: reach + 1]) / lyap[0] if lyap[0] > 0 else np.zeros(0)
    max_rise = max(float(rises.max()), 0.0) if rises.size else 0.0
    return {"final_V": float(lyap[-1]), "V_floor": v_floor, "V_monotone": bool(max_rise <= V_ROUNDOFF),
            "V_max_rise": max_rise}
