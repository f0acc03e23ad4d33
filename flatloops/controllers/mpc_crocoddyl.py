r"""The manipulators' optimal-control problem on Crocoddyl: rigid-body dynamics from Pinocchio,
RK4 knots, box-constrained FDDP (the planner of :class:`~flatloops.controllers.mpc.MPC`).

The problem over the horizon :math:`[t, t + N h]` (N knots of spacing h) is

.. math::

    \min_{u_0..u_{N-1}} \sum_{i<N} h \Big( \tfrac12 \lVert x_i - x^d(t_i^m) \rVert^2_{Q}
      + \tfrac12 \lVert \ddot q_i - \ddot q^d(t_i^m) \rVert^2 \Big)
      + \tfrac12 (x_N - x^d(t_N))^\top P (x_N - x^d(t_N))

subject to :math:`\dot x = (\dot q, \mathrm{ABA}(q, \dot q, u))` (Pinocchio, gravity on),
integrated by RK4 over each knot with :math:`u_i` held, and :math:`|u_i| \le` the run's limits
(``setup.system.u_limits``; SolverBoxFDDP projects the steps onto them). The references are taken
at the knots' midpoints :math:`t_i^m = t_i + h/2` (the RK4 stages span the knot), the terminal
one at :math:`t_N`. Q and P are :func:`~flatloops.controllers.mpc.matched_weights`' (the
flatness poles).

Crocoddyl's ``DifferentialActionModelFreeFwdDynamics`` must equal Pinocchio's ABA with gravity:
under pin 4.1 with crocoddyl 3.2.1 it drops gravity from its dynamics while its derivatives
keep it (a test compares them on UR5 and Panda; the ``mpc`` extra pins pin 4.0.0).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

try:
    import crocoddyl
except ImportError:  # the mpc extra is not installed: MPC says so when it is asked for
    crocoddyl = None

#: iterations of the first (cold) solve; the others warm-start from the shifted plan
COLD_ITERATIONS = 10


def _terminal_residual_class():
    """``L (x - x^d)`` with :math:`L^\\top L = P`: the terminal cost's residual (Crocoddyl's
    weighted-quadratic activation is diagonal, P is not)."""

    class TerminalResidual(crocoddyl.ResidualModelAbstract):
        def __init__(self, state, factor: np.ndarray, reference: np.ndarray):
            super().__init__(state, state.ndx, state.nv, True, True, False)
            self.factor, self.reference = factor, reference.copy()

        def calc(self, data, x, u=None):
            data.r[:] = self.factor @ (x - self.reference)

        def calcDiff(self, data, x, u=None):
            data.Rx[:, :] = self.factor

    return TerminalResidual


def check_gravity(planner, pin_model) -> None:
    """Refuse a Crocoddyl whose dynamics differ from Pinocchio's ABA (gravity on) at a random
    state: crocoddyl 3.2.1 with pin 4.1 drops gravity from its dynamics, silently."""
    from flatloops.errors import InvalidParameter

    rng = np.random.default_rng(0)
    n = planner.n
    x, u = rng.uniform(-1.0, 1.0, 2 * n), rng.uniform(-1.0, 1.0, n)
    want = pin.aba(pin_model, pin_model.createData(), x[:n], x[n:], u)
    got = planner.dynamics(x, u)[n:]
    if not np.allclose(got, want, rtol=1e-9, atol=1e-9 * (1.0 + np.abs(want).max())):
        raise InvalidParameter(
            f"crocoddyl {crocoddyl.__version__} with pin {pin.__version__} computes dynamics that differ "
            f"from Pinocchio's (by {np.abs(got - want).max():.3g} rad/s^2: gravity dropped); "
            'install the pinned versions: pip install "flatloops[mpc]"')


class CrocoddylPlanner:
    """The horizon's problem of one run, re-solved from the measured state by :meth:`solve`.

    Args:
        pin_model: the nominal Pinocchio model (``setup.model.pin_model``).
        knots: N; ``spacing``: h [s].
        weight_x: (2n,) the diagonal of Q; ``terminal``: (2n, 2n) P.
        u_limits: (n,) [N m], ``inf`` where unlimited.
        iterations: iterations of each warm-started solve.
        boxed: box-constrained FDDP (True) or plain FDDP with the inputs clipped afterwards.
    """

    def __init__(self, pin_model, knots: int, spacing: float, weight_x: np.ndarray, terminal: np.ndarray,
                 u_limits: np.ndarray, iterations: int, boxed: bool = True):
        n = pin_model.nv
        self._pin_model = pin_model
        self.n, self.knots, self.spacing, self.iterations = n, knots, spacing, iterations
        self.state = crocoddyl.StateMultibody(pin_model)
        actuation = crocoddyl.ActuationModelFull(self.state)
        limited = np.isfinite(u_limits)
        self._x_costs, self._a_costs = [], []
        running = []
        for _ in range(knots):
            costs = crocoddyl.CostModelSum(self.state, n)
            x_res = crocoddyl.ResidualModelState(self.state, np.zeros(2 * n), n)
            a_res = crocoddyl.ResidualModelJointAcceleration(self.state, np.zeros(n), n)
            costs.addCost("x", crocoddyl.CostModelResidual(
                self.state, crocoddyl.ActivationModelWeightedQuad(weight_x), x_res), 1.0)
            costs.addCost("a", crocoddyl.CostModelResidual(self.state, a_res), 1.0)
            dam = crocoddyl.DifferentialActionModelFreeFwdDynamics(self.state, actuation, costs)
            iam = crocoddyl.IntegratedActionModelRK(dam, crocoddyl.RKType.four, spacing)
            if limited.any():
                bound = np.where(limited, u_limits, 1e30)
                iam.u_lb, iam.u_ub = -bound, bound
            running.append(iam)
            self._x_costs.append(x_res)
            self._a_costs.append(a_res)
        factor = np.linalg.cholesky(terminal).T  # P = L^T L
        self._terminal = _terminal_residual_class()(self.state, factor, np.zeros(2 * n))
        t_costs = crocoddyl.CostModelSum(self.state, n)
        t_costs.addCost("x", crocoddyl.CostModelResidual(self.state, self._terminal), 1.0)
        terminal_model = crocoddyl.IntegratedActionModelEuler(
            crocoddyl.DifferentialActionModelFreeFwdDynamics(self.state, actuation, t_costs), 0.0)
        self.problem = crocoddyl.ShootingProblem(np.zeros(2 * n), running, terminal_model)
        self.solver = (crocoddyl.SolverBoxFDDP if boxed else crocoddyl.SolverFDDP)(self.problem)
        self.solver.th_stop = 1e-12
        self._models = running
        self._warm: tuple | None = None
        self._step = None  # the one-period RK4 step of predict(), made on first use
        check_gravity(self, pin_model)

    def dynamics(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """:math:`\\dot x` of the solver's own model at ``(x, u)`` (its differential model's
        ``xout``, the joint accelerations), for the test against Pinocchio's ABA."""
        dam = self._models[0].differential
        data = dam.createData()
        dam.calc(data, x, u)
        return np.concatenate([x[self.n:], data.xout])

    def predict(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """The nominal model's state ``dt`` [s] after ``x`` with ``u`` held (one RK4 step of the
        solver's own dynamics): the plan's own prediction between knots, for the feedback."""
        if self._step is None or self._step.dt != dt:
            actuation = crocoddyl.ActuationModelFull(self.state)
            costs = crocoddyl.CostModelSum(self.state, self.n)
            dam = crocoddyl.DifferentialActionModelFreeFwdDynamics(self.state, actuation, costs)
            self._step = crocoddyl.IntegratedActionModelRK(dam, crocoddyl.RKType.four, dt)
            self._step_data = self._step.createData()
        self._step.calc(self._step_data, x, u)
        return self._step_data.xnext.copy()

    def solve(self, x0: np.ndarray, references, shift: int):
        """Solve from ``x0`` for the references of :meth:`~flatloops.controllers.mpc.MPC.references`
        (at the knots' midpoints, (N, n) each, and the horizon's end); warm-started from the last
        plan moved on by ``shift`` knots. Returns ``(us, xs, gains, iterations, status)``, the
        status ``converged``, ``max_iter`` or ``stopped`` (no step could be taken)."""
        (p, v, a), _, (p_end, v_end) = references
        for i in range(self.knots):
            self._x_costs[i].reference = np.concatenate([p[i], v[i]])
            self._a_costs[i].reference = a[i]
        self._terminal.reference = np.concatenate([p_end, v_end])
        self.problem.x0 = x0
        if self._warm is None:
            xs = [x0] * (self.knots + 1)
            us = [u for u in self.problem.quasiStatic([x0] * self.knots)]
            iterations = COLD_ITERATIONS
        else:
            xs_old, us_old = self._warm
            xs = [x0, *xs_old[shift + 1:], *[xs_old[-1]] * shift]
            us = [*us_old[shift:], *[us_old[-1]] * shift]
            iterations = self.iterations
        converged = self.solver.solve(xs, us, iterations, False)
        self._warm = (self.solver.xs, self.solver.us)
        status = "converged" if converged else "max_iter" if self.solver.iter >= iterations else "stopped"
        return self.solver.us, self.solver.xs, self.solver.K, self.solver.iter, status


def planner(setup, knots: int, spacing: float, iterations: int, solver: str) -> CrocoddylPlanner:
    """The planner of :class:`~flatloops.controllers.mpc.MPC` for a run of a manipulator: its
    nominal Pinocchio model, weights matched to the run's gains, the run's input limits."""
    from flatloops.controllers.mpc import state_weights

    weight_x, terminal = state_weights(setup.gains.k1, setup.gains.k2)
    return CrocoddylPlanner(setup.model.pin_model, knots, spacing, weight_x, terminal,
                            np.asarray(setup.system.u_limits, float), iterations, boxed=solver == "box-fddp")
