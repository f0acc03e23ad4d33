"""What the controller measures: the sensors' readings of the plant's true state
(:mod:`flatloops.sensing.stage`), from the tables of :mod:`flatloops.parameters.sensors`; the
``sensing`` scenario puts them, and an estimator (:mod:`flatloops.estimators`), between the
plant and the controller."""

from flatloops.sensing.stage import Arrivals, Reading, SensingStage

__all__ = ["Arrivals", "Reading", "SensingStage"]
