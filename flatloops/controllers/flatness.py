r"""``flatness``: flatness-based control in successive loops (paper Eq. 40-41 and 56-57).

.. math::

    x_{46}^* = R^T(\dot x_{13}^d - K_1 e_{13}), \qquad
    u = g(x)^{-1} \big(\dot x_{46}^* - f(x) - K_2 e_{46}\big)

with the analytic :math:`\dot x_{46}^*` of :func:`flatloops.method.loops.outer_loop` (see
:mod:`flatloops.method.loops` for the symbols and the closed loop).
"""

from __future__ import annotations

import numpy as np

from flatloops.controllers.allocating import ALLOCATION, allocated_model
from flatloops.controllers.base import Controller, ControlOutput, Setup
from flatloops.method.gains import Gains
from flatloops.method.loops import outer_loop, successive_loops

_output = tuple.__new__  # builds the NamedTuple without its Python-level __new__ (every step)


class SuccessiveLoops(Controller):
    """The successive loops of the paper for any triangular model, of two stages (the case
    studies) or more (:func:`flatloops.method.loops.successive_loops`).

    Uses ``setup.model`` (the nominal model) and ``setup.gains`` as :math:`K_1, K_2`.
    Reports :math:`x_{46}^*`, :math:`\\dot x_{46}^*` and V (Eq. 45).
    """

    name = "flatness"
    description = "flatness-based control in successive loops (the paper, Eq. 40-41 / 56-57)"
    columns = True  #: step takes columns (flatloops.controllers.vectorised)
    parameters = {"allocation": ALLOCATION}  #: the thrusters' allocation (rov)

    def __init__(self, setup: Setup):
        super().__init__(setup)
        self.model = allocated_model(setup.model, self.param("allocation"))
        self.gains = self.gains_for(setup)
        self._stage1 = self.model.stage1
        self._k1 = self.gains.k1
        stages = self.gains.stages  # each stage's gain as a whole jet: no broadcasting per step
        self.stage_gains = [np.tile(k, (len(stages) - s, 1)) for s, k in enumerate(stages)]

    def gains_for(self, setup: Setup) -> Gains:
        """The gains this law runs with (the setup's; backstepping matches them)."""
        return setup.gains

    def outer_loop(self, x13, x46, p, v, a):
        """Stage 1: ``(e13, x46*, x46*', e46)`` with this controller's :math:`K_1`."""
        return outer_loop(self._stage1, self._k1, x13, x46, p, v, a)

    def stage2_rate(self, x13, x46, e13, x46_star_dot, e46):
        """The rate :math:`\\dot x_{46}^* - K_2 e_{46}` the input must give stage 2."""
        return x46_star_dot - self.gains.k2 * e46

    def step(self, t, x13, x46, ref):
        u, virtual, _, v = successive_loops(self.model, self.stage_gains, x13, x46, ref)
        star = virtual[0]  # the jet of x46*
        return _output(ControlOutput, (u, star[0], star[1], v, None, None))

    def rows_step(self):
        """For the columns prototype of a batch (:class:`~flatloops.controllers.vectorised.ColumnBatch`,
        its stage gains stacked per copy): ``step(x13, x46, p, v, a) -> (u, x46*, V)`` on rows
        (copies, n), bitwise this step's, where the model has such a form
        (:meth:`flatloops.models.PinocchioArm.rows_loops`); None otherwise, and for any subclass
        (their steps are their own)."""
        hook = getattr(self.model, "rows_loops", None)
        gains = self.stage_gains
        if type(self) is not SuccessiveLoops or hook is None or np.ndim(gains[0]) != 3:
            return None
        rows = tuple(np.ascontiguousarray(g.T) for g in (gains[0][0], gains[0][1], gains[1][0]))
        if hook(*(np.zeros_like(rows[0]),) * 5, rows) is None:
            return None
        return lambda x13, x46, p, v, a: hook(x13, x46, p, v, a, rows)
