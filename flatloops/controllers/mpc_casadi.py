r"""The AUV's nonlinear MPC on CasADi: paper Eq. 49-50 with :math:`R(\psi)`, multiple shooting,
one SQP iteration per solve (the planner of :class:`~flatloops.controllers.mpc.MPC`).

Decision variables: the states :math:`X_0..X_N` and the inputs :math:`U_0..U_{N-1}` at N knots of
spacing h. Constraints: :math:`X_0 = x` (the measured state), the gaps
:math:`X_{i+1} - F(X_i, U_i) = 0` with F one RK4 step of h with :math:`U_i` held, and
:math:`|U_i| \le` the run's limits. The cost is the flat output's (the world position and
heading :math:`y = x_{13}`), with the weights of :func:`~flatloops.controllers.mpc.matched_weights`:

.. math::

    \sum_{i<N} h \Big( \tfrac12 \lVert y_i - y^d(t_i) \rVert^2_{q_1}
      + \tfrac12 \lVert \dot y_i - \dot y^d(t_i) \rVert^2_{q_2}
      + \tfrac12 \lVert \ddot y_i - \ddot y^d(t_i) \rVert^2 \Big)
      + \tfrac12 (e_N, \dot e_N)^\top P (e_N, \dot e_N)

with :math:`\dot y = R(\psi) x_{46}` and :math:`\ddot y = R(\psi)(\dot x_{46} + S(r) x_{46})`,
:math:`S(r) x_{46} = (-r v, r u, 0)`: the world-frame rates of the flat output, which the
flatness loops place at the poles :math:`-k_1, -k_2`.

The model is built from the controller's own :class:`~flatloops.models.AUVModel` parameters,
never the plant's (a test holds :meth:`CasadiPlanner.dynamics` to the model to 1e-12).
"""

from __future__ import annotations

import functools

import numpy as np

try:
    import casadi
except ImportError:  # the mpc extra is not installed: MPC says so when it is asked for
    casadi = None

#: SQP iterations of the first (cold) solve; the others warm-start from the shifted plan
COLD_ITERATIONS = 20


def _rates(params, x, u):
    """:math:`\\dot x` of Eq. 49-50 as CasADi expressions of the state x (6) and input u (3)."""
    p = params
    psi, su, sv, r = x[2], x[3], x[4], x[5]
    c, s = casadi.cos(psi), casadi.sin(psi)
    du = (p.Mv * sv * r - p.Xu * su - p.Du * su * casadi.fabs(su) + u[0]) / p.Mu
    dv = (-p.Mu * su * r - p.Yv * sv - p.Dv * sv * casadi.fabs(sv) + u[1]) / p.Mv
    dr = ((p.Mu - p.Mv) * su * sv - p.Nr * r - p.Dr * r * casadi.fabs(r) + u[2]) / p.Mr
    return casadi.vertcat(c * su - s * sv, s * su + c * sv, r, du, dv, dr)


class CasadiPlanner:
    """The horizon's problem of one AUV run (module docstring), re-solved by :meth:`solve`.

    Args:
        params: the nominal :class:`~flatloops.parameters.auv.AUVParameters`.
        knots: N; ``spacing``: h [s]; ``iterations``: SQP (or IPOPT) iterations per warm solve.
        weights: ``(q, P)`` of :func:`~flatloops.controllers.mpc.matched_weights`, (3, 2), (3, 2, 2).
        u_limits: (3,) [N, N, N m], ``inf`` where unlimited.
        solver: ``qrqp`` (SQP with CasADi's active-set QP) or ``ipopt``.

    The problem's CasADi functions depend on these values only, and hold no state of a run (the
    warm start is the planner's): planners of equal problems share them (``_problem``), which
    saves about 1 s and 45 MB a run after the first in a process.
    """

    def __init__(self, params, knots: int, spacing: float, iterations: int, weights, u_limits: np.ndarray,
                 solver: str = "qrqp"):
        self.knots, self.iterations = knots, iterations
        q, p_terminal = (np.asarray(w, float) for w in weights)
        key = (params, knots, float(spacing), int(iterations), tuple(q.ravel()), tuple(p_terminal.ravel()),
               tuple(np.asarray(u_limits, float)), solver)
        self._rate, self.solver, self._cold, self._lbw, self._ubw = _problem(*key)
        self._ng = 6 * (knots + 1)
        self._warm = None

    def dynamics(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """:math:`\\dot x` of the planner's own model at ``(x, u)``, for the test against
        :class:`~flatloops.models.AUVModel`."""
        return np.asarray(self._rate(x, u), float).ravel()

    def solve(self, x0: np.ndarray, references, shift: int):
        """Solve from ``x0`` for the references at the knots' starts and the horizon's end
        (:meth:`~flatloops.controllers.mpc.MPC.references`), warm-started from the last plan moved
        on by ``shift`` knots. Returns ``(us, xs, gains, iterations, status)`` (no gains; the
        status ``converged``, ``max_iter`` or CasADi's own word, lower case)."""
        _, (p, v, a), (p_end, v_end) = references
        n, m = self.knots, 6 * (self.knots + 1)
        params = np.concatenate([x0, np.concatenate([p, v, a], axis=1).ravel(), p_end, v_end])
        if self._warm is None:
            w0 = np.concatenate([np.tile(x0, n + 1), np.zeros(3 * n)])
            solver, lam_x, lam_g = self._cold, np.zeros(len(w0)), np.zeros(self._ng)
        else:
            w, lam_x, lam_g = self._warm
            X, U = w[:m].reshape(n + 1, 6), w[m:].reshape(n, 3)
            X = np.concatenate([X[shift:], np.repeat(X[-1:], shift, axis=0)])
            U = np.concatenate([U[shift:], np.repeat(U[-1:], shift, axis=0)])
            X[0] = x0
            w0 = np.concatenate([X.ravel(), U.ravel()])
            solver = self.solver
        out = solver(x0=w0, p=params, lbx=self._lbw, ubx=self._ubw, lbg=0.0, ubg=0.0, lam_x0=lam_x,
                     lam_g0=lam_g)
        w = np.asarray(out["x"], float).ravel()
        self._warm = (w, np.asarray(out["lam_x"], float).ravel(), np.asarray(out["lam_g"], float).ravel())
        stats = solver.stats()
        us = np.clip(w[m:].reshape(n, 3), self._lbw[m:m + 3], self._ubw[m:m + 3])
        word = str(stats.get("return_status", "unknown"))
        status = ("converged" if stats.get("success") else "max_iter" if "Maximum_Iter" in word
                  else word.lower())
        return us, w[:m].reshape(n + 1, 6), None, int(stats.get("iter_count", 0)), status


@functools.lru_cache(maxsize=16)
def _problem(params, knots: int, spacing: float, iterations: int, q: tuple, p_terminal: tuple,
             u_limits: tuple, solver: str):
    """The CasADi functions of one NMPC problem: the model's rate, the warm and the cold solver,
    and the bounds of the decision variables (see :class:`CasadiPlanner`)."""
    q, p_terminal = np.reshape(q, (3, 2)), np.reshape(p_terminal, (3, 2, 2))
    u_limits = np.asarray(u_limits, float)
    xs, us = casadi.SX.sym("x", 6), casadi.SX.sym("u", 3)
    rate_of = casadi.Function("rate", [xs, us], [_rates(params, xs, us)])
    k1 = rate_of(xs, us)
    k2 = rate_of(xs + 0.5 * spacing * k1, us)
    k3 = rate_of(xs + 0.5 * spacing * k2, us)
    k4 = rate_of(xs + spacing * k3, us)
    step = casadi.Function("F", [xs, us], [xs + spacing / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)])

    def world(x, u):  # the flat output's rate and acceleration
        psi, body = x[2], x[3:6]
        c, s = casadi.cos(psi), casadi.sin(psi)
        rot = casadi.vertcat(casadi.horzcat(c, -s, 0), casadi.horzcat(s, c, 0), casadi.horzcat(0, 0, 1))
        rates = rate_of(x, u)[3:6]
        turn = casadi.vertcat(-x[5] * x[4], x[5] * x[3], 0)
        return rot @ body, rot @ (rates + turn)

    X = casadi.SX.sym("X", 6, knots + 1)
    U = casadi.SX.sym("U", 3, knots)
    x0 = casadi.SX.sym("x0", 6)
    ref = casadi.SX.sym("ref", 9, knots)  # p, v, a at the knots' starts
    ref_end = casadi.SX.sym("ref_end", 6)
    cost, gaps = 0, [X[:, 0] - x0]
    for i in range(knots):
        rate_y, acc_y = world(X[:, i], U[:, i])
        e, de, dde = X[0:3, i] - ref[0:3, i], rate_y - ref[3:6, i], acc_y - ref[6:9, i]
        cost += spacing * 0.5 * (casadi.sumsqr(np.sqrt(q[:, 0]) * e)
                                 + casadi.sumsqr(np.sqrt(q[:, 1]) * de) + casadi.sumsqr(dde))
        gaps.append(X[:, i + 1] - step(X[:, i], U[:, i]))
    rate_end, _ = world(X[:, knots], casadi.DM.zeros(3))
    e, de = X[0:3, knots] - ref_end[0:3], rate_end - ref_end[3:6]
    for a in range(3):
        pair = casadi.vertcat(e[a], de[a])
        cost += 0.5 * casadi.mtimes([pair.T, p_terminal[a], pair])
    w = casadi.vertcat(casadi.vec(X), casadi.vec(U))
    nlp = {"x": w, "p": casadi.vertcat(x0, casadi.vec(ref), ref_end), "f": cost,
           "g": casadi.vertcat(*gaps)}
    quiet = {"print_time": False, "error_on_fail": False}
    if solver == "ipopt":
        options = {**quiet, "ipopt": {"print_level": 0, "max_iter": iterations, "sb": "yes",
                                      "warm_start_init_point": "yes"}}
        cold_options = {**quiet, "ipopt": {"print_level": 0, "sb": "yes"}}
    else:
        options = {**quiet, "qpsol": "qrqp", "max_iter": iterations, "print_header": False,
                   "print_iteration": False, "print_status": False,
                   "qpsol_options": {"print_iter": False, "print_header": False, "print_info": False,
                                     "error_on_fail": False}}
        cold_options = dict(options, max_iter=COLD_ITERATIONS)
    plugin = "ipopt" if solver == "ipopt" else "sqpmethod"
    warm = casadi.nlpsol("nmpc", plugin, nlp, options)
    cold = casadi.nlpsol("nmpc_cold", plugin, nlp, cold_options)
    limited = np.where(np.isfinite(u_limits), u_limits, casadi.inf)
    nx = 6 * (knots + 1)
    lbw = np.concatenate([np.full(nx, -casadi.inf), np.tile(-limited, knots)])
    ubw = np.concatenate([np.full(nx, casadi.inf), np.tile(limited, knots)])
    return rate_of, warm, cold, lbw, ubw


def planner(setup, knots: int, spacing: float, iterations: int, solver: str) -> CasadiPlanner:
    """The planner of :class:`~flatloops.controllers.mpc.MPC` for a run of the AUV: its nominal
    model's parameters, weights matched to the run's gains, the run's input limits."""
    from flatloops.controllers.mpc import matched_weights

    return CasadiPlanner(setup.model.params, knots, spacing, iterations,
                         matched_weights(setup.gains.k1, setup.gains.k2),
                         np.asarray(setup.system.u_limits, float), solver)
