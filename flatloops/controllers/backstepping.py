r"""Backstepping (paper Appendix, Eq. 66): the successive loops plus the cross term
:math:`-R^T e_{13}` that cancels the coupling in :math:`\dot V`.

.. math::

    u = g^{-1}\big(\dot x_{46}^* - f(x) - K_2 e_{46} - R^T e_{13}\big)

Closed loop with the exact model: :math:`\dot e_{13} = -K_1 e_{13} + R e_{46}`,
:math:`\dot e_{46} = -K_2 e_{46} - R^T e_{13}`, so
:math:`\dot V = -e_{13}^T K_1 e_{13} - e_{46}^T K_2 e_{46} < 0` for every gain > 0.

Matched gains. The cross term moves the poles: per axis (R = I) they are the roots of
:math:`s^2 + (k_1 + k_2) s + k_1 k_2 + 1`. :func:`matched_gains` picks
:math:`k_1', k_2'` with :math:`k_1' + k_2' = k_1 + k_2` and :math:`k_1' k_2' + 1 = k_1 k_2`, the
roots of :math:`\kappa^2 - (k_1 + k_2)\kappa + k_1 k_2 - 1`, so that backstepping has the poles
:math:`-k_1, -k_2` of the flatness controller (possible when :math:`k_1 k_2 > 1`). With
``setup.match`` False (``--no-match``) the gains are used as given.
"""

from __future__ import annotations

import numpy as np

from flatloops.controllers.base import ControlOutput
from flatloops.controllers.flatness import SuccessiveLoops, _output
from flatloops.errors import InvalidParameter
from flatloops.method.gains import Gains
from flatloops.method.loops import successive_loops


def matched_gains(gains: Gains) -> Gains:
    """Backstepping gains with the closed-loop poles -k1, -k2 of the flatness controller."""
    k1, k2 = gains.k1, gains.k2
    bad = np.nonzero(k1 * k2 <= 1.0)[0]
    if bad.size:
        i = int(bad[0])
        raise InvalidParameter(
            f"backstepping cannot match the poles of k1 = {k1[i]:g}, k2 = {k2[i]:g} on axis {i + 1}: "
            "needs k1 k2 > 1 (or --no-match to use the gains as given)")
    total, root = k1 + k2, np.sqrt((k1 - k2) ** 2 + 4.0)
    low, high = (total - root) / 2, (total + root) / 2
    return Gains.of(np.where(k1 <= k2, low, high), np.where(k1 <= k2, high, low), k1.size)


class Backstepping(SuccessiveLoops):
    """Eq. 66 for n stages: :class:`SuccessiveLoops` with the cross term
    :math:`-g_{i-1}^T z_{i-1}` in every stage after the first (two stages: :math:`-R^T e_{13}`)."""

    name = "backstepping"
    columns = True  #: step takes columns (flatloops.controllers.vectorised)
    description = "backstepping (paper Appendix, Eq. 66, n stages): successive loops plus -g^T z cross terms"

    def gains_for(self, setup):
        """Two stages: the matched gains (unless ``match`` is off); more stages: as given (no
        closed form matches n poles)."""
        if setup.match and len(setup.gains.stages) == 2:
            return matched_gains(setup.gains)
        return setup.gains

    def step(self, t, x13, x46, ref):
        u, virtual, _, v = successive_loops(self.model, self.stage_gains, x13, x46, ref, backstepping=True)
        star = virtual[0]  # the jet of x46*
        return _output(ControlOutput, (u, star[0], star[1], v, None, None))
