r"""The sensors of one run (or of a batch's copies, elementwise): readings of the true state at
each sensor's instants, with noise, bias, quantization and dropouts, delivered when they arrive.

At control instant :math:`k` (time :math:`t_k = kT`), sensor :math:`s` with stride
:math:`N_s` = :meth:`~flatloops.parameters.sensors.Sensor.period_steps` takes a reading when
:math:`k` is a multiple of :math:`N_s`: its **time of validity** is :math:`t_k` exactly, its value

.. math::

    y = Q\big(\mathrm{wrap}(s_k[\text{reads}] + b + \sigma \odot z)\big)

(:math:`b` the per-run bias, :math:`z` standard normal, :math:`Q` rounding to the resolution;
NaN and ``valid`` False with the dropout's probability). It **arrives** after its latency
:math:`L` (the acoustic fix's grows with range) and is given to the estimator at the first
control instant at or after :math:`t_k + L`: instant :math:`k + \lceil L / T \rceil`. A sensor
faster than the loop is read at every instant.

Every random number is drawn before the run from a generator per copy seeded by the run's seed
(a stream of its own, apart from the ``noise`` scenario's), so that a batch's copy reads, bitwise,
what the same run alone reads.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from flatloops.parameters.sensors import Sensor

#: the generator stream of the sensors (a run's seed, then this): apart from the noise scenario's
STREAM = 0x5E45


@dataclass(frozen=True)
class Reading:
    """One reading, as a single run's estimator receives it.

    Attributes:
        time: its time of validity [s] (when what it reports was true).
        value: what it reports, one entry per :attr:`~flatloops.parameters.sensors.Sensor.labels`
            (NaN when not valid).
        valid: the sensor's validity flag (False: a dropout).
    """

    time: float
    value: np.ndarray
    valid: bool


@dataclass(frozen=True)
class Arrivals:
    """What one sensor delivered at one control instant, over a batch's copies (rows).

    Attributes:
        arrived: (copies,) whether a reading arrived for each copy.
        time: (copies,) its time of validity [s] (NaN where none arrived).
        step: (copies,) the control instant of its time of validity (-1 where none arrived).
        value: (copies, entries) the reading (NaN where none arrived or it is not valid).
        valid: (copies,) its validity flag (False where none arrived).
    """

    arrived: np.ndarray
    time: np.ndarray
    step: np.ndarray
    value: np.ndarray
    valid: np.ndarray

    def for_copy(self, i: int) -> list[Reading]:
        """Copy ``i``'s readings as a single run's estimator receives them (a list, empty when
        none arrived)."""
        if not self.arrived[i]:
            return []
        return [Reading(float(self.time[i]), self.value[i].copy(), bool(self.valid[i]))]

    @classmethod
    def of_readings(cls, readings: list[Reading], entries: int, period: float) -> Arrivals:
        """One copy's arrivals from its list of readings (at most one; the latest if more)."""
        if not readings:
            return cls(np.zeros(1, bool), np.full(1, np.nan), np.full(1, -1), np.full((1, entries), np.nan),
                       np.zeros(1, bool))
        r = readings[-1]
        return cls(np.ones(1, bool), np.array([r.time]), np.array([round(r.time / period)]),
                   np.asarray(r.value, float).reshape(1, entries), np.array([r.valid]))


class _Channel:
    """One sensor over the copies: its pre-drawn randoms and the readings on their way."""

    def __init__(self, sensor: Sensor, steps: int, period: float, generators: list):
        self.sensor, self.period = sensor, period
        self.stride = sensor.period_steps(period)
        self.reads = np.array(sensor.reads)
        d = len(sensor.reads)
        count = steps // self.stride + 1
        copies = len(generators)
        self.z = np.empty((count, copies, sensor.draws))
        self.bias = np.zeros((copies, d))
        self.dropped = np.zeros((count, copies), bool)
        for i, rng in enumerate(generators):  # each copy's draws in one order, whatever the batch
            self.z[:, i] = rng.standard_normal((count, self.z.shape[2]))
            if sensor.bias is not None:
                self.bias[i] = rng.standard_normal(d) * np.asarray(sensor.bias)
            if sensor.dropout > 0:
                self.dropped[:, i] = rng.random(count) < sensor.dropout
        self.wrap = np.array(sensor.wrap, int)
        self.pending: deque = deque()  # (step, value, valid, arrival step), oldest first

    def sample(self, k: int, truth: np.ndarray) -> None:
        """Take the reading of instant ``k`` of the true states ``truth`` (rows: copies)."""
        s = self.sensor
        j = k // self.stride
        value = truth[:, self.reads]
        value = s.corrupt(value, self.z[j], self.bias)
        if len(self.wrap):
            value[:, self.wrap] = np.remainder(value[:, self.wrap] + math.pi, 2 * math.pi) - math.pi
        if s.resolution > 0:
            value = np.round(value / s.resolution) * s.resolution
        valid = ~self.dropped[j]
        value[~valid] = np.nan
        late = np.ceil(np.asarray(s.latencies(truth), float) / self.period - 1e-9).astype(int)
        arrival = k + np.broadcast_to(np.maximum(late, 0), (len(truth),))
        self.pending.append((k, value, valid, arrival))

    def deliver(self, k: int, copies: int) -> Arrivals | None:
        """The readings that arrive at instant ``k`` (None: none for any copy)."""
        out = None
        for step, value, valid, arrival in self.pending:
            here = arrival == k
            if not here.any():
                continue
            if out is None:
                out = (np.zeros(copies, bool), np.full(copies, np.nan), np.full(copies, -1),
                       np.full((copies, value.shape[1]), np.nan), np.zeros(copies, bool))
            arrived, time, steps, values, valids = out
            arrived |= here
            time[here], steps[here] = step * self.period, step
            values[here], valids[here] = value[here], valid[here]
        while self.pending and self.pending[0][3].max() <= k:
            self.pending.popleft()
        return None if out is None else Arrivals(*out)


class SensingStage:
    """The sensors of a run, over ``copies`` copies (one: a single run), read at every control
    instant (module docstring).

    Args:
        sensors: the sensor table (:data:`flatloops.parameters.sensors.SENSORS`).
        steps: control steps of the run (instants 0..steps).
        period: the control period T [s].
        seeds: one seed per copy (the run's seed).
    """

    def __init__(self, sensors: tuple[Sensor, ...], steps: int, period: float, seeds):
        self.sensors = tuple(sensors)
        self.copies = len(seeds)
        generators = [np.random.default_rng([int(seed), STREAM]) for seed in seeds]
        self._channels = [_Channel(s, steps, period, generators) for s in self.sensors]
        c = self.copies
        self._empty = {s.name: Arrivals(np.zeros(c, bool), np.full(c, np.nan), np.full(c, -1),
                                        np.full((c, len(s.reads)), np.nan), np.zeros(c, bool))
                       for s in self.sensors}

    def read(self, k: int, x13: np.ndarray, x46: np.ndarray) -> dict[str, Arrivals]:
        """The readings that arrive at instant ``k``, by sensor name, from the true states
        ``(x13, x46)`` of every copy (rows) at that instant."""
        truth = np.concatenate([x13, x46], axis=1)
        out = {}
        for channel in self._channels:
            if k % channel.stride == 0:
                channel.sample(k, truth)
            arrived = channel.deliver(k, self.copies)
            out[channel.sensor.name] = self._empty[channel.sensor.name] if arrived is None else arrived
        return out
