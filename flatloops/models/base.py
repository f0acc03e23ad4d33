r"""Controller-side models in the triangular form of the paper (Eq. 35-37, 51-52).

.. math::

    \dot x_{13} = R(x_{13})\, x_{46}, \qquad \dot x_{46} = f(x) + g(x)\, u .

A model is the controller's belief about the plant: it is built from its own parameters (or
from Pinocchio reading the MJCF file) and never reads the MuJoCo plant's internal state.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from flatloops.method.columns import matvec
from flatloops.method.kinematics import Stage1Map


class TriangularModel(ABC):
    """:math:`\\dot x_{13} = R x_{46}`, :math:`\\dot x_{46} = f + g u` with ``n`` inputs.

    Attributes:
        n: dimension of :math:`x_{13}`, :math:`x_{46}` and :math:`u`.
        stage1: the map :math:`R` of stage 1.
        stages: the number of stages of the chain (2 here; see :mod:`flatloops.method.loops` for more).

    The generic successive loops (:func:`flatloops.method.loops.successive_loops`) use a model through
    :meth:`stage_states` and :meth:`stage_inverse`; this class defines them for two stages.
    """

    n: int
    stage1: Stage1Map
    stages: int = 2
    #: whether the stage hooks also take columns, states of shape (n, copies), giving per column
    #: the values of one vector bitwise (:mod:`flatloops.method.columns`; batched runs rely on it)
    columns: bool = False

    def fused_loops(self, x13, x46, reference, gains, backstepping=False, disturbance=None):
        """The whole two-stage successive loops for columns in one compiled call, or None (the
        default: :func:`~flatloops.method.loops.successive_loops` then goes stage by stage).
        A model that gives it returns ``(u, jet of x46*, z1, z2)``, every value bitwise the
        stage-by-stage form's (the AUV's: ``auv_loops`` in ``flatloops/native/auv_columns.c``)."""
        return None

    def fused_law(self, law: str, x13, x46, reference, constants: tuple):
        """A built-in law's whole step for columns in one compiled call, or None (the default:
        the law runs its NumPy columns form). ``law``: ``"ctc"`` (``constants`` K1, K2; gives
        ``(u, jet of x46*, e13, e46)``) or ``"smc"`` (lam, K2, phi, eta; gives ``(u, x46*, s)``),
        every value bitwise that form's (the AUV's: ``auv_ctc`` and ``auv_smc`` in
        ``flatloops/native/auv_columns.c``)."""
        return None

    def same_as(self, other: TriangularModel) -> bool:
        """Whether ``other`` is the same model (type and parameters): copies of one batch share
        one model object when it is."""
        return other is self

    def stage_states(self, x13: np.ndarray, x46: np.ndarray) -> list[np.ndarray]:
        """The jet of each stage's state (rows: value, derivatives), as far as the loops need
        it: ``[[x13, x13'], [x46]]`` with :math:`\\dot x_{13} = R x_{46}`."""
        return [np.array((x13, self.stage1.rate(x13, x46))), x46[None]]

    def stage_inverse(self, stage: int, x13: np.ndarray, x46: np.ndarray, rate: np.ndarray,
                      states: list[np.ndarray]) -> np.ndarray:
        """The jet of stage ``stage``'s virtual control (the input for the last stage), given
        the jet ``rate`` that the stage's state must follow: stage 1, :math:`(R^T w, (R^T w)')`;
        stage 2, :math:`u = g^{-1}(\\dot x_{46}^* - f)`."""
        if stage == 1:
            return self.stage1.pull_back_jet(x13, x46, rate)
        return self.input_for(x13, x46, rate[0])[None]

    def coupling_transpose(self, stage: int, x13, x46, z: np.ndarray, states) -> np.ndarray:
        """The jet of :math:`g_{stage}^T z` (backstepping's cross term) from the jet of z; for two
        stages only stage 1 with the value alone: :math:`R^T z_1`."""
        return self.stage1.pull_back(x13, x46, z[0], z[0])[0][None]
    input_method: str = "g^-1 (a - f) with a linear solve"  #: how input_for computes u, for reports

    def last_gain(self, x13: np.ndarray, x46: np.ndarray) -> np.ndarray:
        """:math:`g_n` of the last stage, :math:`\\dot x_n = f_n + g_n u` (here stage 2's input
        gain)."""
        return self.input_gain(x13, x46)

    def last_state(self, x13: np.ndarray, x46: np.ndarray) -> np.ndarray:
        """:math:`x_n`, the last stage's state (here x46)."""
        return x46

    def last_rate(self, x13: np.ndarray, x46: np.ndarray, u: np.ndarray) -> np.ndarray:
        """:math:`\\dot x_n = f_n + g_n u` for the input ``u`` (through
        :meth:`generalized_input` where the actuators are not the axes)."""
        return self.drift(x13, x46) + matvec(self.input_gain(x13, x46), self.generalized_input(x13, x46, u))

    def allocate(self, x13: np.ndarray, x46: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """The actuator inputs that give the generalized force ``tau`` (one per axis): ``tau``
        itself, where every axis has its actuator; a thrust allocation on a vehicle with more
        thrusters than axes (:class:`~flatloops.models.rov.ROVModel`)."""
        return tau

    def generalized_input(self, x13: np.ndarray, x46: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The generalized force of the actuator inputs ``u``: ``u`` itself here; :math:`B u`
        for thrusters."""
        return u

    def for_limits(self, limits: np.ndarray) -> TriangularModel:
        """This model for a run whose actuators are limited to ``limits``: itself, unless its
        inputs come from an allocation that must respect them."""
        return self

    @abstractmethod
    def drift(self, x13: np.ndarray, x46: np.ndarray) -> np.ndarray:
        """:math:`f(x)`: the stage-2 acceleration with zero input."""

    @abstractmethod
    def input_gain(self, x13: np.ndarray, x46: np.ndarray) -> np.ndarray:
        """:math:`g(x)` (n x n, invertible)."""

    def input_for(self, x13: np.ndarray, x46: np.ndarray, x46_dot: np.ndarray) -> np.ndarray:
        """The input that makes stage 2 move at rate ``x46_dot``:
        :math:`u = g(x)^{-1} (\\dot x_{46} - f(x))` (paper Eq. 39, 54).

        Subclasses may override this with a cheaper closed form of the same expression (the
        Pinocchio arm uses RNEA, since :math:`g^{-1}(a - f) = M a + C + G`); a test holds every
        override to this generic form.
        """
        return np.linalg.solve(self.input_gain(x13, x46), x46_dot - self.drift(x13, x46))
