r"""The estimator interface: between the sensors and the controller, as small as the controller's.

Under the ``sensing`` scenario the controller no longer reads the plant's state: it receives an
estimate of it, made from the sensors' readings (:mod:`flatloops.sensing`). An estimator is a
class (or any callable) that flatloops calls once per run with an :class:`EstimatorSetup`, and
whose :meth:`Estimator.estimate` it calls at every control instant, before the controller:

.. code-block:: python

    from flatloops.estimators import Estimator

    class LastEncoder(Estimator):
        name = "last-encoder"

        def __init__(self, setup):
            super().__init__(setup)
            self.x13, self.x46 = (v.copy() for v in setup.initial_state)

        def estimate(self, t, readings, u):
            for reading in readings["encoders"]:      # those that arrived since the last instant
                if reading.valid:
                    self.x13 = reading.value          # and no velocity: x46 stays as it started
            return self.x13, self.x46

At the start of a run (``__init__``) it is given (:class:`EstimatorSetup`): the system
(:class:`~flatloops.controllers.SystemInfo`, the controller's), the **nominal** model (the
controller's, never the plant), the sensor table (:class:`~flatloops.parameters.sensors.Sensor`:
what each reads, its rate, noise, resolution, latency, dropouts), the control period [s], the
state the run starts in (a machine homed at its start) and its own parameters.

At each control instant :math:`t_k` (``estimate(t, readings, u)``): ``readings`` maps each sensor's
name to the list of readings that arrived since the last instant (:class:`~flatloops.sensing.Reading`:
``time`` of validity [s], ``value``, ``valid``; empty when none arrived: a slow sensor's list is
empty most instants); ``u`` is the input the controller commanded at the previous instant (zeros at
the first), the one held since. It returns the state estimate the controller receives: ``(x13,
x46)`` or an :class:`Estimate`, which may also carry a covariance of ``(x13, x46)``.

Metrics are of the truth, always: the tracking errors are the plant's true state's, and each row
adds the estimation error (``est_rms_e13``, ``est_rms_e46``) and names its estimator. ``truth``
(the default) hands the controller the true state and reads no sensor.

Like controllers, an estimator is given by a built-in name (``flatloops.estimators.ESTIMATORS``),
an entry point of
the group ``flatloops.estimators``, ``module:attribute`` or the class itself; it declares
``systems`` and ``parameters`` (``--estimator-param NAME=VALUE``). Batches call a class whose
``rows`` is written over a copies axis once for all copies (the built-ins:
``columns = True``), any other copy by copy.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from flatloops.controllers.base import Parameter, SystemInfo
from flatloops.errors import InvalidParameter
from flatloops.models.base import TriangularModel
from flatloops.parameters.sensors import Sensor
from flatloops.sensing.stage import Arrivals


@dataclass(frozen=True)
class EstimatorSetup:
    """What an estimator is given at the start of a run.

    Attributes:
        system: the system as the controller knows it (:class:`~flatloops.controllers.SystemInfo`).
        model: the nominal model (the controller's, built fresh; never the plant).
        sensors: the sensor table of the run, by name.
        control_period: time between control instants [s].
        initial_state: ``(x13, x46)`` the run starts in.
        params: the estimator's own parameters as the user gave them, by name.
    """

    system: SystemInfo
    model: TriangularModel
    sensors: Mapping[str, Sensor]
    control_period: float
    initial_state: tuple[np.ndarray, np.ndarray]
    params: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))


@dataclass(frozen=True)
class Estimate:
    """An estimator's output at one instant: ``x13``, ``x46`` (what the controller receives) and,
    optionally, the covariance of ``(x13, x46)`` stacked (shape (2 n13, 2 n13))."""

    x13: np.ndarray
    x46: np.ndarray
    covariance: np.ndarray | None = None


class Estimator:
    """Base of the estimators: keeps ``setup``, checks the parameters, defines :meth:`estimate`.

    Attributes:
        name: its label in rows and tables (read from the class's own body, never inherited).
        description: one line for listings.
        systems: names of the systems it supports (None: every system).
        parameters: what ``--estimator-param`` may set (:class:`~flatloops.controllers.Parameter`).
        columns: whether ``rows`` takes every copy of a batch at once (read from the class's
            own body only).
    """

    name: str = ""
    description: str = ""
    systems: tuple[str, ...] | None = None
    parameters: Mapping[str, Parameter] = MappingProxyType({})
    columns: bool = False

    def __init__(self, setup: EstimatorSetup):
        self.setup = setup
        unknown = sorted(set(setup.params) - set(self.parameters))
        if unknown:
            raise InvalidParameter(f"estimator {self.name or type(self).__name__!r} has no parameter "
                                   f"{unknown[0]!r}; it takes: {', '.join(self.parameters) or 'none'}")

    def param(self, name: str) -> float:
        """The value of declared parameter ``name`` for this run (the user's or the default)."""
        return self.parameters[name].value(name, self.setup)

    def estimate(self, t: float, readings: Mapping[str, list], u: np.ndarray) -> Estimate | tuple:
        """The state estimate at time ``t`` [s] from the ``readings`` that arrived since the last
        instant (by sensor name) and the input ``u`` commanded at the last one."""
        raise NotImplementedError(f"{type(self).__name__} must define estimate(t, readings, u)")

    @classmethod
    def batch(cls, estimators: Sequence[Estimator]):
        """A batched form of ``estimators`` (one per copy, all of this class): an object whose
        ``rows(t, arrivals, u)`` takes every copy's arrivals and inputs (rows) and returns
        ``(x13, x46, covariance or None)`` as rows; the copies one by one by default."""
        return LoopedEstimators(estimators)


def as_estimate(out, n13: int) -> Estimate:
    """An estimator's return value as an :class:`Estimate`, checked (shapes, finite)."""
    if isinstance(out, Estimate):
        est = out
    else:
        try:
            x13, x46 = out
        except (TypeError, ValueError):
            raise ValueError(f"returned a {type(out).__name__}; return (x13, x46) or an Estimate") from None
        est = Estimate(x13, x46)
    x13, x46 = np.asarray(est.x13, float), np.asarray(est.x46, float)
    if x13.shape != (n13,) or x46.shape != (n13,):
        raise ValueError(f"returned x13 of shape {x13.shape} and x46 of shape {x46.shape}; "
                         f"both must be ({n13},)")
    return Estimate(x13, x46, None if est.covariance is None else np.asarray(est.covariance, float))


class LoopedEstimators:
    """Every copy's own estimator called in turn, each with its copy's readings (the batch of a
    class without columns)."""

    def __init__(self, estimators: Sequence[Estimator]):
        self.estimators = list(estimators)

    def rows(self, t: float, arrivals: Mapping[str, Arrivals], u: np.ndarray):
        n13 = len(self.estimators[0].setup.initial_state[0])
        x13 = np.empty((len(self.estimators), n13))
        x46 = np.empty_like(x13)
        for i, est in enumerate(self.estimators):
            readings = {name: a.for_copy(i) for name, a in arrivals.items()}
            out = as_estimate(est.estimate(t, readings, u[i].copy()), n13)
            x13[i], x46[i] = out.x13, out.x46
        return x13, x46, None


class ColumnsEstimator(Estimator):
    """Base of the built-in estimators: their state has a leading copies axis, and one object
    estimates every copy of a batch (:meth:`rows`); a single run is a batch of one, so that a
    batch's copy is, bitwise, the same run alone."""

    def __init__(self, setup: EstimatorSetup, _setups: Sequence[EstimatorSetup] | None = None):
        super().__init__(setup)
        self.setups = list(_setups) if _setups is not None else [setup]
        self.copies = len(self.setups)
        self.period = setup.control_period
        self.sensors = setup.sensors
        self.k = -1  # the last instant estimated
        self.start(np.stack([s.initial_state[0] for s in self.setups]).astype(float),
                   np.stack([s.initial_state[1] for s in self.setups]).astype(float))

    def start(self, x13: np.ndarray, x46: np.ndarray) -> None:
        """Set the state at t = 0 from the copies' initial states (rows)."""
        raise NotImplementedError

    def rows(self, t: float, arrivals: Mapping[str, Arrivals], u: np.ndarray):
        """Every copy's estimate at instant ``t``: ``(x13, x46, covariance or None)``, rows."""
        raise NotImplementedError

    def estimate(self, t, readings, u):
        arrivals = {name: Arrivals.of_readings(list(readings.get(name, ())), len(s.reads), self.period)
                    for name, s in self.sensors.items()}
        x13, x46, cov = self.rows(t, arrivals, np.asarray(u, float)[None])
        return Estimate(x13[0], x46[0], None if cov is None else cov[0])

    @classmethod
    def batch(cls, estimators):
        if len(estimators) == 1:
            return estimators[0]
        first = estimators[0]
        return cls(first.setup, [e.setup for e in estimators])

    def step_of(self, t: float) -> int:
        """The control instant of time ``t`` [s]."""
        return round(t / self.period)
