"""``truth``: the controller is given the plant's true state and no sensor is read (what every
run did before the ``sensing`` scenario; the default)."""

from __future__ import annotations

from flatloops.estimators.base import Estimator


class Truth(Estimator):
    """The true state, as it is (the runner hands it over; no sensor is read)."""

    name = "truth"
    description = "the plant's true state (no sensor read): the default"
    truth = True  #: the runner gives the controller the true state itself

    def estimate(self, t, readings, u):  # never called: the runner reads the truth itself
        raise RuntimeError("truth is handed over by the runner")
