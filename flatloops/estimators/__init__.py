"""State estimators between the sensors and the controller (:mod:`flatloops.estimators.base`),
by name.

Built in:

- ``truth``: the true state, no sensor read (the default);
- ``filtered-difference`` (manipulators): encoder differences through libfranka's low-pass;
- ``joint-kf`` (manipulators): a Kalman filter on each joint's encoder;
- ``flat-kf`` (arm, UR5, Panda, AUV): Rigatos' derivative-free Kalman filter on the flat
  coordinates (:mod:`~flatloops.estimators.flat_kalman`);
- ``ekf`` (AUV, ROV): an extended Kalman filter fusing IMU, DVL, depth and the acoustic fix with
  the vehicle's model (:mod:`~flatloops.estimators.ekf`).
"""

from __future__ import annotations

from flatloops.estimators.base import ColumnsEstimator, Estimate, Estimator, EstimatorSetup, LoopedEstimators
from flatloops.estimators.difference import FilteredDifference
from flatloops.estimators.ekf import VehicleEKF
from flatloops.estimators.flat_kalman import FlatKalman
from flatloops.estimators.joint_kalman import JointKalman
from flatloops.estimators.loading import DEFAULT, ESTIMATORS, EstimatorSpec, resolve_estimator
from flatloops.estimators.truth import Truth

for _cls in (Truth, FilteredDifference, JointKalman, FlatKalman, VehicleEKF):
    ESTIMATORS.register(_cls.name, _cls)


def built_in_for(system: str) -> list[str]:
    """The built-in estimators that support ``system``, ``truth`` first."""
    return [name for name in ESTIMATORS.keys() if resolve_estimator(name).supports(system)]


__all__ = [
    "DEFAULT",
    "ESTIMATORS",
    "ColumnsEstimator",
    "Estimate",
    "Estimator",
    "EstimatorSetup",
    "EstimatorSpec",
    "FilteredDifference",
    "FlatKalman",
    "JointKalman",
    "LoopedEstimators",
    "Truth",
    "VehicleEKF",
    "built_in_for",
    "resolve_estimator",
]
