"""The sensors' readings as an environment's agent observes them (``observation="sensors"``).

Per sensor, in the order of its table (:data:`flatloops.parameters.sensors.SENSORS`): the values
of its latest valid reading (0 before the first), ``fresh`` (1 when a reading arrived at this
instant, valid or not), ``valid`` (1 when the latest reading that arrived was valid: 0 after a
dropout, the values then held from the one before) and ``age`` (the time since the time of
validity of the held values [s]; since the start before the first). A sensor of d entries takes
d + 3 values; the reference follows, as in the state observation.
"""

from __future__ import annotations

import numpy as np


class ReadingsObservation:
    """The readings part of the observation of ``copies`` copies (rows), held between arrivals."""

    def __init__(self, sensors, copies: int):
        self.sensors = tuple(sensors)
        self.copies = copies
        self.size = sum(len(s.reads) + 3 for s in self.sensors)  #: values per copy
        self.reset(np.arange(copies))

    def reset(self, rows) -> None:
        """Forget what ``rows`` observed (their episodes begin)."""
        if not hasattr(self, "_values"):
            self._values = [np.zeros((self.copies, len(s.reads))) for s in self.sensors]
            self._fresh = np.zeros((self.copies, len(self.sensors)))
            self._valid = np.zeros((self.copies, len(self.sensors)))
            self._since = np.zeros((self.copies, len(self.sensors)))
        for v in self._values:
            v[rows] = 0.0
        self._fresh[rows] = self._valid[rows] = self._since[rows] = 0.0

    def update(self, t: float, arrivals: dict, rows=slice(None)) -> np.ndarray:
        """Take the ``arrivals`` of instant ``t`` [s] (every copy, rows) and return the
        observation of ``rows``, shape (len(rows), size)."""
        for j, sensor in enumerate(self.sensors):
            a = arrivals[sensor.name]
            ok = a.arrived & a.valid
            self._values[j][ok] = a.value[ok]
            self._since[ok, j] = a.time[ok]
            self._fresh[:, j] = a.arrived
            self._valid[:, j] = np.where(a.arrived, a.valid, self._valid[:, j])
        parts = []
        for j, values in enumerate(self._values):
            parts += [values[rows], self._fresh[rows, j : j + 1], self._valid[rows, j : j + 1],
                      t - self._since[rows, j : j + 1]]
        return np.concatenate(parts, axis=1)
