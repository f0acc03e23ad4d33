r"""What each machine measures: its sensors, with their rates, noise, resolution, latency and
dropouts, and where each figure comes from (the ``sensing`` scenario, :mod:`flatloops.sensing`).

A sensor reads entries of the true state :math:`s = (x_{13}, x_{46})` (indices into the two
halves stacked) at the instants of its own rate; each reading has a **time of validity** (when the
state it reports was true) and arrives after a **latency**. On a manipulator the encoders read the
joint angles only (no velocity sensor: Franka's velocity is the numerical derivative of the angles,
a maintainer in frankaemika/franka_ros issue 289); a vehicle's IMU gives attitude and angular rate
(with a gyro bias), its DVL the body velocity at a few Hz, late, sometimes invalid, the ROV's
pressure sensor its depth, and an acoustic fix its horizontal position once a second, late by the
sound's travel time.

Where a vendor publishes a figure it is used; where none is public the value is an assumption,
said so in :attr:`Sensor.source` with what others use. The tables are :data:`SENSORS` by system.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SOUND_SPEED = 1500.0  #: speed of sound in water [m/s] (the acoustic fix's travel time)
#: encoder resolution of every manipulator joint [rad]: 2 pi / 2^19 (19-bit absolute encoders;
#: an assumption: Franka and Universal Robots do not publish theirs)
ENCODER_RESOLUTION = 2 * math.pi / 2**19


@dataclass(frozen=True)
class Sensor:
    """One sensor: which state entries it reads, how often, how noisily, how late.

    Attributes:
        name: its name, the key of its readings (``encoders``, ``imu``, ``dvl``, ...).
        reads: indices into the stacked true state :math:`(x_{13}, x_{46})` it reports, in order.
        labels: a name with unit per entry read.
        rate: readings per second [Hz]; a sensor is read at the control instants closest to its
            own (every ``round(1 / (rate T))`` instants of period T, at least every instant).
        noise: standard deviation of the white noise on each entry [its unit].
        resolution: the quantization step of each reading [its unit] (0: none), after the noise.
        latency: from a reading's time of validity to its arrival [s]; it is given to the
            estimator at the first control instant at or after its arrival.
        dropout: the probability that a reading is invalid (its ``valid`` flag False, its value NaN).
        bias: the standard deviation of a constant bias per entry, drawn once per run (a gyro's
            turn-on bias) [its unit]; 0: none.
        wrap: the entries that are angles, reported in (-pi, pi] [rad].
        source: where the figures come from (vendor, paper, or "assumption: ...").
    """

    name: str
    reads: tuple[int, ...]
    labels: tuple[str, ...]
    rate: float
    noise: tuple[float, ...]
    resolution: float = 0.0
    latency: float = 0.0
    dropout: float = 0.0
    bias: tuple[float, ...] | None = None
    wrap: tuple[int, ...] = ()
    source: str = ""

    def period_steps(self, control_period: float) -> int:
        """Control instants between two readings at control period ``control_period`` [s]."""
        return max(1, round(1.0 / (self.rate * control_period)))

    def latencies(self, truth) -> float:
        """The latency of readings of the true states ``truth`` (rows: copies) [s]: the fixed one."""
        return self.latency

    @property
    def longest_latency(self) -> float:
        """The latest a reading can arrive after its time of validity [s]."""
        return self.latency

    @property
    def draws(self) -> int:
        """Standard normal draws per reading (one per entry read)."""
        return len(self.reads)

    @property
    def random(self) -> bool:
        """Whether its readings depend on the seed (noise, bias or dropouts; quantization alone
        does not)."""
        return bool(any(self.noise) or self.dropout or any(self.bias or ()))

    def corrupt(self, value: np.ndarray, z: np.ndarray, bias: np.ndarray) -> np.ndarray:
        """The readings of true values ``value`` (rows: copies) with the standard normal draws
        ``z`` and each copy's ``bias``, before quantization: the white noise and the bias added."""
        return value + bias + np.asarray(self.noise, float) * z

    def variance(self) -> np.ndarray:
        """The variance of each entry of a reading: its noise's plus its quantization's
        (:math:`\\Delta^2 / 12`)."""
        return np.asarray(self.noise, float) ** 2 + self.resolution**2 / 12.0

    def reading_covariance(self, states: np.ndarray) -> np.ndarray:
        """The error covariance of readings at the states ``states`` (rows: copies, the stacked
        :math:`(x_{13}, x_{46})`): shape (copies, d, d), here the same for every state."""
        matrix = np.diag(self.variance())
        return np.broadcast_to(matrix, (len(states), *matrix.shape))

    def scaled_noise(self, factor: float) -> Sensor:
        """This sensor with its noise and bias ``factor`` times as large."""
        from dataclasses import replace

        return replace(self, noise=tuple(factor * v for v in self.noise),
                       bias=None if self.bias is None else tuple(factor * v for v in self.bias))



@dataclass(frozen=True)
class AcousticFix(Sensor):
    """A horizontal position fix from an acoustic positioning system (USBL): range and bearing
    from a receiver at ``receiver`` (x, y [m]) ``height`` [m] above the vehicle's plane, each with
    its own error; late by ``latency`` plus the sound's travel time, range / :data:`SOUND_SPEED`.

    Attributes:
        range_error: the range's standard deviation, a fraction of the range.
        bearing_error: the bearing's standard deviation [rad]: a cross-range error of range x it.
    """

    receiver: tuple[float, float] = (0.0, 0.0)
    height: float = 10.0
    range_error: float = 0.002
    bearing_error: float = math.radians(1.0)
    #: the longest range a filter remembers the travel time of [m] (0.2 s of sound)
    max_range: float = 300.0

    @property
    def longest_latency(self) -> float:
        return self.latency + self.max_range / SOUND_SPEED

    @property
    def draws(self) -> int:
        return 2  # one along the line of sight, one across it

    @property
    def random(self) -> bool:
        return bool(super().random or self.range_error or self.bearing_error)

    def corrupt(self, value: np.ndarray, z: np.ndarray, bias: np.ndarray) -> np.ndarray:
        """The fix's errors along and across the line of sight from the receiver (its own noise
        and bias are not used)."""
        radial, across = self.radial_tangential_std(value[:, 0], value[:, 1])
        _, _, c, sn = self.geometry(value[:, 0], value[:, 1])
        er, et = radial * z[:, 0], across * z[:, 1]
        return value + np.stack([er * c - et * sn, er * sn + et * c], axis=1)

    def reading_covariance(self, states: np.ndarray) -> np.ndarray:
        return self.covariance(states[:, self.reads[0]], states[:, self.reads[1]])

    def scaled_noise(self, factor: float) -> AcousticFix:
        from dataclasses import replace

        return replace(super().scaled_noise(factor), range_error=factor * self.range_error,
                       bearing_error=factor * self.bearing_error)

    def geometry(self, x, y):
        """For positions ``x``, ``y`` [m] (arrays): the slant range [m], the horizontal distance
        [m] and the unit horizontal vector from the receiver (cos, sin)."""
        dx, dy = x - self.receiver[0], y - self.receiver[1]
        horizontal = np.hypot(dx, dy)
        safe = np.where(horizontal > 1e-9, horizontal, 1.0)
        c, s = np.where(horizontal > 1e-9, dx / safe, 1.0), np.where(horizontal > 1e-9, dy / safe, 0.0)
        return np.sqrt(horizontal**2 + self.height**2), horizontal, c, s

    def radial_tangential_std(self, x, y):
        """The fix's error along and across the line of sight [m] at ``x``, ``y``: the range
        error x the slant range, the bearing error x the horizontal distance."""
        slant, horizontal, _, _ = self.geometry(x, y)
        return self.range_error * slant, self.bearing_error * horizontal

    def covariance(self, x, y):
        """The fix's 2 x 2 error covariance [m^2] at positions ``x``, ``y`` (arrays of copies):
        shape (copies, 2, 2)."""
        sr, st = self.radial_tangential_std(x, y)
        _, _, c, s = self.geometry(x, y)
        a, b = sr**2, st**2
        return np.stack([np.stack([a * c * c + b * s * s, (a - b) * c * s], -1),
                         np.stack([(a - b) * c * s, a * s * s + b * c * c], -1)], -2)

    def latencies(self, truth):
        return self.latency + self.geometry(truth[:, self.reads[0]], truth[:, self.reads[1]])[0] / SOUND_SPEED


def _encoders(n: int, rate: float, where: str, labels: tuple[str, ...] | None = None) -> Sensor:
    return Sensor(
        "encoders", tuple(range(n)), labels or tuple(f"q{i + 1} [rad]" for i in range(n)), rate, (0.0,) * n,
        resolution=ENCODER_RESOLUTION,
        source=f"{where}; resolution 2 pi / 2^19 rad (assumption: 19-bit absolute encoders, "
               "no published figure), no noise beyond it, no latency within the cycle, no velocity sensor")


#: uuv_simulator's (and RotorS') IMU defaults, the ADIS16448's: gyro noise density
#: 0.00033937 rad/s/sqrt(Hz) and turn-on bias sigma 0.5 deg/s = 0.0087 rad/s
GYRO_DENSITY, GYRO_TURN_ON = 0.00033937, 0.0087
IMU_RATE = 100.0  #: [Hz] (the issue's 100-1000 Hz; the estimators predict between readings)
HEADING_STD = math.radians(1.0)  #: AHRS heading [rad] (assumption: magnetometer-aided, 1 deg)
TILT_STD = math.radians(0.2)  #: AHRS roll and pitch [rad] (assumption: gravity-aided, 0.2 deg)
GYRO_STD = GYRO_DENSITY * math.sqrt(IMU_RATE)  #: white noise per reading at IMU_RATE [rad/s]
IMU_SOURCE = (f"assumption: an AHRS at {IMU_RATE:g} Hz, heading 1 deg, roll and pitch 0.2 deg; gyro noise "
              "density 0.00033937 rad/s/sqrt(Hz) and turn-on bias 0.0087 rad/s, the ADIS16448 defaults "
              "of uuv_simulator's and RotorS' IMU plugins")
#: Water Linked DVL A50: 2-15 Hz with altitude, 5-6 Hz at 1.5-14 m; 0.19 s from the time of
#: validity to the report in the vendor's example; resolution 0.1 mm/s
DVL_RATE, DVL_LATENCY, DVL_RESOLUTION = 5.0, 0.19, 1e-4
DVL_STD = 0.005  #: [m/s] (assumption: the order of the A50's long-term accuracy at these speeds)
DVL_DROPOUT = 0.05  #: (assumption: one report in twenty invalid, the validity flag down)
DVL_SOURCE = ("Water Linked DVL A50: 5 Hz (its 5-6 Hz at 1.5-14 m altitude), 0.19 s from validity to report "
              "(vendor's example), 0.1 mm/s resolution; noise 5 mm/s and 5 % invalid reports: assumptions")
#: Water Linked Underwater GPS: under 0.2 % of range and 1 deg of bearing; about 1 Hz in simulators
FIX_RATE = 1.0
FIX_SOURCE = ("Water Linked Underwater GPS: range error 0.2 % and bearing error 1 deg (its 'under 0.2 % of "
              "range', '1 deg' taken as 1 sigma), 1 Hz as simulators use, late by range / 1500 m/s; the "
              "receiver 10 m above the vehicle at the origin (assumption)")
#: Blue Robotics Bar30 (TE MS5837-30BA): 0.2 mbar resolution, 2 mm of sea water
DEPTH_RESOLUTION = 0.2e2 / (1025.0 * 9.81)  # [m]
DEPTH_RATE, DEPTH_STD = 10.0, 0.002
DEPTH_SOURCE = ("Blue Robotics Bar30 (TE MS5837-30BA): 0.2 mbar resolution (2 mm of sea water); 10 Hz "
                "and 2 mm noise: assumptions")


def _auv() -> tuple[Sensor, ...]:
    # the AUV's state: x, y, psi | u, v, r (indices 0-2 | 3-5)
    return (
        Sensor("imu", (2, 5), ("psi [rad]", "r [rad/s]"), IMU_RATE, (HEADING_STD, GYRO_STD),
               bias=(0.0, GYRO_TURN_ON), wrap=(0,), source=IMU_SOURCE),
        Sensor("dvl", (3, 4), ("u [m/s]", "v [m/s]"), DVL_RATE, (DVL_STD, DVL_STD), DVL_RESOLUTION,
               DVL_LATENCY, DVL_DROPOUT, source=DVL_SOURCE),
        AcousticFix("fix", (0, 1), ("x [m]", "y [m]"), FIX_RATE, (0.0, 0.0), source=FIX_SOURCE),
    )


def _rov() -> tuple[Sensor, ...]:
    # the ROV's state: x, y, z, phi, theta, psi | u, v, w, p, q, r (indices 0-5 | 6-11)
    return (
        Sensor("imu", (3, 4, 5, 9, 10, 11), ("phi [rad]", "theta [rad]", "psi [rad]", "p [rad/s]",
                                             "q [rad/s]", "r [rad/s]"), IMU_RATE,
               (TILT_STD, TILT_STD, HEADING_STD, GYRO_STD, GYRO_STD, GYRO_STD),
               bias=(0.0, 0.0, 0.0, GYRO_TURN_ON, GYRO_TURN_ON, GYRO_TURN_ON), wrap=(0, 1, 2),
               source=IMU_SOURCE),
        Sensor("dvl", (6, 7, 8), ("u [m/s]", "v [m/s]", "w [m/s]"), DVL_RATE, (DVL_STD,) * 3, DVL_RESOLUTION,
               DVL_LATENCY, DVL_DROPOUT, source=DVL_SOURCE),
        Sensor("depth", (2,), ("z [m]",), DEPTH_RATE, (DEPTH_STD,), DEPTH_RESOLUTION, source=DEPTH_SOURCE),
        AcousticFix("fix", (0, 1), ("x [m]", "y [m]"), FIX_RATE, (0.0, 0.0), source=FIX_SOURCE),
    )


PANDA_SOURCE = "Franka Panda: joint angles at 1 kHz (libfranka's control loop)"
UR_SOURCE = "Universal Robots e-Series: joint angles at 500 Hz (RTDE)"
ARM_SOURCE = "the planar arm: joint angles at 1 kHz (assumption: as the Panda)"
FLEX_SOURCE = ("the elastic-joint arm: link and rotor angles at 1 kHz (assumption: an encoder on each side "
               "of every spring, as on DLR's and Spong's arms)")

FLEX_LABELS = ("q1 [rad]", "q2 [rad]", "q3 [rad]", "theta1 [rad]", "theta2 [rad]", "theta3 [rad]")

#: every system's sensors (the ``sensing`` scenario), by system name
SENSORS: dict[str, tuple[Sensor, ...]] = {
    "arm": (_encoders(3, 1000.0, ARM_SOURCE),),
    "ur5": (_encoders(6, 500.0, UR_SOURCE),),
    "panda": (_encoders(7, 1000.0, PANDA_SOURCE),),
    "flexarm": (_encoders(6, 1000.0, FLEX_SOURCE, FLEX_LABELS),),
    "flexarm-stiff": (_encoders(6, 1000.0, FLEX_SOURCE, FLEX_LABELS),),
    "auv": _auv(),
    "rov": _rov(),
}
