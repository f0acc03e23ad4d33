r"""``mpc``: model-predictive control on the field's own solvers, the optimisation baseline.

One controller, one planner per system (:data:`PLANNERS`): Crocoddyl's box-constrained FDDP
on the manipulators (:mod:`flatloops.controllers.mpc_crocoddyl`), CasADi's SQP on the AUV
(:mod:`flatloops.controllers.mpc_casadi`). Both need the ``mpc`` extra
(``pip install "flatloops[mpc]"``); without it, asking for ``mpc`` says so in one line.

Schedule. At every ``solve_rate`` instant (a divisor of the control rate) the planner solves the
horizon's problem from the measured state with the reference ahead (``setup.reference``, the
preview), warm-started from the last plan shifted by one solve period; one solver iteration per
solve (``iterations``) after a cold first solve. Between solves the plan is applied at the
control rate: knot j's input :math:`u_j` (held over the knot, as the planner's model holds it),
plus, with ``riccati``, the solver's feedback :math:`-K_j (x - \hat x)` on the deviation from
the plan's own prediction :math:`\hat x` (the nominal model integrated from the knot's state by
RK4 at the control period), clipped to the input limits. Every input the controller returns
is within ``setup.system.u_limits``: the plan is box-constrained, the feedback clipped.

Weights matched to the flatness poles (:func:`matched_weights`). On each axis of the flat output
:math:`y` (the manipulators' q, the AUV's position and heading), with
:math:`e = y - y^d`, the stage cost :math:`\tfrac12 (q_1 e^2 + q_2 \dot e^2 + (\ddot y - \ddot
y^d)^2)` on the double integrator :math:`\ddot e = w` is the LQR problem whose optimal law is
:math:`w = -\sqrt{q_1} e - \sqrt{q_2 + 2\sqrt{q_1}} \dot e`. The flatness loops close
:math:`\ddot e = -k_1 k_2 e - (k_1 + k_2) \dot e` (poles :math:`-k_1, -k_2`), so
:math:`q_1 = (k_1 k_2)^2`, :math:`q_2 = k_1^2 + k_2^2`; the terminal cost is the Riccati
solution :math:`P = \begin{pmatrix} k_1 k_2 (k_1 + k_2) & k_1 k_2 \\ k_1 k_2 & k_1 + k_2
\end{pmatrix}` (the cost-to-go beyond the horizon). With its default weights MPC's nominal
closed loop therefore has the flatness law's stiffness: a comparison under mismatch compares
planners, not gains. Other weights come from other gains (``--k1``, ``--k2``), as for every law.

Parameters (``--param``): ``solve_rate`` [Hz], ``horizon`` [s], ``knot`` [s] (the knot spacing:
a multiple of the control period that divides the solve period), ``iterations``, ``riccati``
(1: feedback between solves, 0: the plan's inputs alone) and ``solver`` (a word). Defaults per
system: the manipulators 100 Hz, 10 ms RK4 knots, 0.25 s, Riccati feedback, ``box-fddp``; the
AUV 20 Hz, 50 ms knots, 3 s, no feedback (the SQP gives no gains), ``qrqp``.

Each step reports its solve (iterations and a status: ``converged``, ``max_iter`` (the expected
end of a solve of one iteration) or the solver's own word for any other end) in
``ControlOutput.solver`` at the solve instants; the row's ``compute`` counts them.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from flatloops.controllers.base import Controller, ControlOutput, Parameter, Setup
from flatloops.errors import InvalidParameter
from flatloops.registry import Registry
from flatloops.util.compute_time import SolverReport

#: what ``pip install`` needs for ``mpc``
EXTRA = 'pip install "flatloops[mpc]"'


@dataclass(frozen=True)
class PlannerKind:
    """A planner of :class:`MPC` and its defaults on the systems it serves.

    Attributes:
        module: the module of the planner (``flatloops.controllers.mpc_...``), imported on use.
        needs: the package it needs (named in the error when it is missing).
        solve_rate: default re-solves per second [Hz]; ``horizon``: default [s].
        riccati: default feedback between solves (1 or 0); ``feedback``: whether it has gains.
        solvers: the words ``solver`` may take, the default first.
    """

    module: str
    needs: str
    solve_rate: float
    horizon: float
    riccati: float
    feedback: bool
    solvers: tuple[str, ...]


_CROCODDYL = PlannerKind("flatloops.controllers.mpc_crocoddyl", "crocoddyl", 100.0, 0.25, 1.0, True,
                         ("box-fddp", "fddp"))
_CASADI = PlannerKind("flatloops.controllers.mpc_casadi", "casadi", 20.0, 3.0, 0.0, False,
                      ("qrqp", "ipopt"))

#: system name -> its planner
PLANNERS: Registry[PlannerKind] = Registry("MPC planner")
for _name in ("arm", "ur5", "panda"):
    PLANNERS.register(_name, _CROCODDYL)
PLANNERS.register("auv", _CASADI)


def matched_weights(k1: np.ndarray, k2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The stage weights ``(q1, q2)`` per axis and the terminal P, (n, 2, 2), whose LQR law on
    the flat output's double integrator has the flatness poles :math:`-k_1, -k_2` (module
    docstring)."""
    k1, k2 = np.asarray(k1, float), np.asarray(k2, float)
    q = np.stack([(k1 * k2) ** 2, k1**2 + k2**2], axis=-1)
    p = np.empty((len(k1), 2, 2))
    p[:, 0, 0], p[:, 0, 1], p[:, 1, 0], p[:, 1, 1] = k1 * k2 * (k1 + k2), k1 * k2, k1 * k2, k1 + k2
    return q, p


def state_weights(k1, k2) -> tuple[np.ndarray, np.ndarray]:
    """:func:`matched_weights` laid out on the state ``(y, y')`` of n axes: the (2n,) diagonal of
    Q and the (2n, 2n) terminal P."""
    q, p = matched_weights(k1, k2)
    n = len(q)
    big = np.zeros((2 * n, 2 * n))
    for i in range(n):
        big[np.ix_([i, n + i], [i, n + i])] = p[i]
    return np.concatenate([q[:, 0], q[:, 1]]), big


def _kind(setup: Setup) -> PlannerKind:
    return PLANNERS.get(setup.system.name)


def _given(setup: Setup, name: str):
    """The value of parameter ``name`` in this run (the user's, else its default), unchecked."""
    return MPC.parameters[name].value(name, setup, checked=False)


def _multiple(big: float, small: float) -> int | None:
    """``big / small`` if it is a whole number (to 1e-9), else None."""
    ratio = big / small
    return round(ratio) if abs(ratio - round(ratio)) < 1e-9 * max(1.0, ratio) and round(ratio) >= 1 else None


def _check_solve_rate(value: float, setup: Setup) -> str | None:
    rate = 1.0 / setup.system.control_period
    if not (math.isfinite(value) and value > 0):
        return "> 0 and finite"
    if value > rate * (1 + 1e-12) or _multiple(rate, value) is None:
        return f"a divisor of the control rate, {rate:g} Hz (at most it; e.g. {rate / 10:g})"
    return None


def _check_knot(value: float, setup: Setup) -> str | None:
    period = setup.system.control_period
    solve = 1.0 / _given(setup, "solve_rate")
    if not (math.isfinite(value) and value > 0) or _multiple(value, period) is None \
            or _multiple(solve, value) is None:
        return (f"a multiple of the control period ({period * 1e3:g} ms) that divides the solve period "
                f"({solve * 1e3:g} ms)")
    return None


def _check_horizon(value: float, setup: Setup) -> str | None:
    knot = _given(setup, "knot")
    if not (math.isfinite(value) and value >= knot * (1 - 1e-9)) or _multiple(value, knot) is None:
        return f"a whole number (>= 1) of knots of {knot * 1e3:g} ms"
    if value / knot > 2000:
        return f"at most 2000 knots of {knot * 1e3:g} ms"
    return None


def _check_iterations(value: float, setup: Setup) -> str | None:
    return None if value >= 1 and value == int(value) and value <= 1000 else "a whole number from 1 to 1000"


def _check_riccati(value: float, setup: Setup) -> str | None:
    if value not in (0.0, 1.0):
        return "0 (the plan's inputs alone) or 1 (the solver's feedback between solves)"
    if value == 1.0 and not _kind(setup).feedback:
        return f"0 on {setup.system.name} (its solver, {_kind(setup).needs}, gives no feedback gains)"
    return None


def _check_solver(value: str, setup: Setup) -> str | None:
    allowed = _kind(setup).solvers
    return None if value in allowed else f"one of {', '.join(allowed)} on {setup.system.name}"


class MPC(Controller):
    """Model-predictive control, one planner per system (module docstring)."""

    name = "mpc"
    description = ("model-predictive control with the reference ahead: Crocoddyl box-FDDP on the "
                   "manipulators, CasADi SQP on the AUV (needs the mpc extra)")
    systems = tuple(PLANNERS.keys())
    in_default_suite = False  # its own suite, results/suite-mpc
    parameters = MappingProxyType({
        "solve_rate": Parameter("Hz", "re-solves per second (a divisor of the control rate)",
                                lambda s: min(_kind(s).solve_rate, 1.0 / s.system.control_period),
                                _check_solve_rate),
        "knot": Parameter("s", "knot spacing of the plan", lambda s: 1.0 / _given(s, "solve_rate"),
                          _check_knot),
        "horizon": Parameter("s", "length of the plan", lambda s: _horizon_default(s), _check_horizon),
        "iterations": Parameter("", "solver iterations per re-solve (the first solve takes more)", 1.0,
                                _check_iterations),
        "riccati": Parameter("", "0/1: the solver's feedback gains applied between solves",
                             lambda s: _kind(s).riccati, _check_riccati),
        "solver": Parameter("", "the solver: box-fddp, fddp (manipulators); qrqp, ipopt (AUV)",
                            lambda s: _kind(s).solvers[0], _check_solver, choices=("box-fddp", "fddp", "qrqp",
                                                                                    "ipopt")),
    })

    def __init__(self, setup: Setup):
        super().__init__(setup)
        kind = _kind(setup)
        try:
            module = importlib.import_module(kind.module)
        except ImportError as exc:
            raise InvalidParameter(f"controller 'mpc' on {setup.system.name} needs {kind.needs} "
                                   f"({exc.name} is not installed): {EXTRA}") from None
        if getattr(module, kind.needs.replace("-", "_"), None) is None:
            raise InvalidParameter(f"controller 'mpc' on {setup.system.name} needs {kind.needs}, "
                                   f"which is not installed: {EXTRA}")
        period = setup.system.control_period
        values = {name: self.param(name) for name in self.parameters}
        self.solve_every = _multiple(1.0 / values["solve_rate"], period)  # control steps per solve
        self.knot_steps = _multiple(values["knot"], period)  # control steps per knot
        self.knots = _multiple(values["horizon"], values["knot"])
        self.riccati = values["riccati"] == 1.0
        self.period, self.knot = period, values["knot"]
        self.u_max = np.asarray(setup.system.u_limits, float)
        self.planner = module.planner(setup, self.knots, self.knot, int(values["iterations"]),
                                      values["solver"])
        self._grid_step = self.knot / 2
        self._preview = setup.reference
        # the references of every solve from one preview call (a run's reference ends; a setup
        # made outside a run holds its reference for all time, sampled at each solve)
        self._grid = (reference_grid(setup.reference, self._grid_step, 2 * self.knots + 2)
                      if math.isfinite(setup.reference.duration) else None)
        self._k = 0
        self._plan = None

    def references(self, t: float):
        """The planner's references for a solve at ``t`` [s]: ``(p, v, a)`` at the knots'
        midpoints and at their starts, (N, n) each, and ``(p, v)`` at the horizon's end."""
        if self._grid is None:
            start, g = 0, self._preview(t + np.arange(2 * self.knots + 1) * self._grid_step)
        else:
            start, g = int(round(t / self._grid_step)), self._grid
        mid = start + 1 + 2 * np.arange(self.knots)
        begin = start + 2 * np.arange(self.knots)
        end = start + 2 * self.knots
        return ((g.p[mid], g.v[mid], g.a[mid]), (g.p[begin], g.v[begin], g.a[begin]), (g.p[end], g.v[end]))

    def step(self, t, x13, x46, ref):
        k, self._k = self._k, self._k + 1
        x = np.concatenate([x13, x46])
        report = None
        since = k % self.solve_every
        if since == 0:  # a solve instant
            us, xs, gains, iterations, status = self.planner.solve(
                x, self.references(t), self.solve_every // self.knot_steps)
            self._plan = (us, xs, gains)
            report = SolverReport(int(iterations), status)
        us, xs, gains = self._plan
        j, within = divmod(since, self.knot_steps)
        u = np.array(us[j], dtype=float)
        if self.riccati:
            if within == 0:
                self._x_hat = np.array(xs[j], dtype=float)
            else:
                self._x_hat = self.planner.predict(self._x_hat, np.asarray(us[j]), self.period)
            u -= np.asarray(gains[j]) @ (x - self._x_hat)
        np.clip(u, -self.u_max, self.u_max, out=u)
        return ControlOutput(u, solver=report)


def reference_grid(preview, step: float, beyond: int):
    """The reference every ``step`` [s] from 0 to the run's end and ``beyond`` steps past it, from
    one preview call: past the end (where a horizon reaches) the reference goes on as its
    second-order Taylor expansion at the end, :math:`p + v\tau + a\tau^2/2`, ``v + a tau``, a
    (a consistent reference; holding the last position would ask to stop at once)."""
    duration = preview.duration
    inside = int(math.floor(duration / step + 1e-9)) + 1
    times = np.arange(inside + beyond) * step
    grid = preview(np.minimum(times, duration))
    end = preview(duration)
    tau = np.maximum(times - duration, 0.0)[:, None]
    past = tau[:, 0] > 0
    p, v, a = (np.array(f, dtype=float) for f in grid[:3])
    p[past] = (end.p + end.v * tau + 0.5 * end.a * tau**2)[past]
    v[past] = (end.v + end.a * tau)[past]
    a[past] = end.a
    return type(grid)(p, v, a, *grid[3:])


def _horizon_default(setup: Setup) -> float:
    """The planner's default horizon, rounded to whole knots."""
    knot = _given(setup, "knot")
    return max(1, round(_kind(setup).horizon / knot)) * knot

