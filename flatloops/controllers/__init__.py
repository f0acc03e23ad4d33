"""Tracking controllers behind one interface (:mod:`flatloops.controllers.base`), by name.

Built in, with ``setup.match`` (the default) every one gets the nominal closed-loop poles
-k1, -k2 of ``flatness``:

- ``flatness``: the paper's successive loops with K1, K2;
- ``backstepping``: Eq. 66 (n stages: -g^T z cross terms), two stages with the matched gains of
  :func:`backstepping.matched_gains`
  (``match=False``: K1, K2 as given);
- ``ctc``: computed torque, Kp = K1 K2, Kd = K1 + K2;
- ``pd``: PD with Kp = M0 K1 K2, Kd = M0 (K1 + K2), M0 the model's inertia at the start;
- ``flatness-i``: the successive loops with an integral stage ahead (poles -K0, -K1, ...),
  conditional-integration anti-windup (:mod:`~flatloops.controllers.integral`);
- ``flatness-dob``: the successive loops with an extended-state observer of the last stage's
  lumped disturbance (:mod:`~flatloops.controllers.disturbance_observer`);
- ``smc``: boundary-layer sliding mode, s = e' + K1 e (:mod:`~flatloops.controllers.sliding_mode`);
- ``adaptive``: Slotine-Li with Pinocchio's regressor, manipulators only
  (:mod:`~flatloops.controllers.adaptive`);
- on the elastic-joint arm, ``rigid-ctc``, ``composite`` and ``flat-ff-pd``
  (:mod:`flatloops.controllers.elastic`).

Any other controller is given by a spec that :func:`resolve` turns into a factory: a name
registered by an installed package under the entry-point group ``flatloops.controllers``, or
``module:attribute`` (the module imported from the current folder or the environment), or
``fmu:PATH.fmu``, a co-simulation FMU of FMI 2.0 or 3.0 (:mod:`~flatloops.controllers.fmu`), or a
controller in another process, ``process:"CMD ARGS"`` or ``zmq:ENDPOINT``
(:mod:`~flatloops.controllers.remote`).
"""

from __future__ import annotations

from flatloops.controllers.adaptive import SlotineLi
from flatloops.controllers.backstepping import Backstepping, matched_gains
from flatloops.controllers.base import Controller, Parameter, Setup, SystemInfo, system_info
from flatloops.controllers.ctc import ComputedTorque
from flatloops.controllers.disturbance_observer import DisturbanceObserverLoops
from flatloops.controllers.elastic import Composite, FlatFeedforwardPD, RigidComputedTorque
from flatloops.controllers.flatness import SuccessiveLoops
from flatloops.controllers.fmu import fmu_controller
from flatloops.controllers.integral import IntegralSuccessiveLoops
from flatloops.controllers.learned import LearnedResidual
from flatloops.controllers.loading import CONTROLLERS, ENTRY_POINT_GROUP, SCHEMES, ControllerSpec, resolve
from flatloops.controllers.mpc import MPC
from flatloops.controllers.output import ControlOutput, as_output
from flatloops.controllers.pd import PD
from flatloops.controllers.remote import process_controller, zmq_controller
from flatloops.controllers.sliding_mode import SlidingMode
from flatloops.controllers.vectorised import LoopedBatch
from flatloops.util.compute_time import SolverReport

for _cls in (SuccessiveLoops, Backstepping, ComputedTorque, PD, IntegralSuccessiveLoops,
             DisturbanceObserverLoops, SlidingMode, SlotineLi, RigidComputedTorque, Composite,
             FlatFeedforwardPD, MPC, LearnedResidual):
    CONTROLLERS.register(_cls.name, _cls)
SCHEMES.register("fmu", fmu_controller)
SCHEMES.register("process", process_controller)
SCHEMES.register("zmq", zmq_controller)


def build_controller(spec, setup: Setup):
    """A fresh controller for one run: ``spec`` (name, ``module:attribute`` or factory) called
    with ``setup``."""
    return resolve(spec).build(setup)


__all__ = [
    "CONTROLLERS",
    "ENTRY_POINT_GROUP",
    "SCHEMES",
    "PD",
    "Backstepping",
    "ComputedTorque",
    "ControlOutput",
    "Controller",
    "ControllerSpec",
    "DisturbanceObserverLoops",
    "IntegralSuccessiveLoops",
    "LearnedResidual",
    "MPC",
    "LoopedBatch",
    "Parameter",
    "Setup",
    "SlidingMode",
    "SlotineLi",
    "SolverReport",
    "SuccessiveLoops",
    "SystemInfo",
    "as_output",
    "build_controller",
    "fmu_controller",
    "matched_gains",
    "resolve",
    "system_info",
]
