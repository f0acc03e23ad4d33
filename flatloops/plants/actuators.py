r"""The machines' actuators, for the ``actuators`` scenario: what lies between the input a law
computes and the force the plant receives.

An actuator model turns the law's command into the applied input once per control instant, as
the machine's interface does (libfranka runs its filter and rate limiter on each 1 kHz command;
an ESC takes one command per update): a discrete-time stage of the loop, between the controller
and MuJoCo's ``ctrl``, held over the control period like any input. Every model starts *settled
at the first command* (the machine was holding its state before the run began: no jump at t =
0). The controller is told only the nominal limits (``setup.system.u_limits``). MuJoCo's own
actuator dynamics are not exact here: under RK4, every plant's integrator, a ``filterexact``
actuator measured 6.2e-3 off :math:`1 - e^{-t/\tau}` over 100 ms at tau = 30 ms (exact under
Euler and implicitfast only), ``filter`` 3.9e-9; these stages are exact to round-off.

- :class:`MotorLag`: a first-order lag :math:`\tau_m \dot y = \mathrm{clip}(u) - y` (a motor's
  current loop), discretised exactly for the held command: :math:`y_{k+1} = y_k + a (u_k - y_k)`,
  :math:`a = 1 - e^{-T/\tau_m}`, so that a step's response at the instants is
  :math:`1 - e^{-t/\tau_m}` to round-off.
- :class:`FrankaTorqueInterface`: libfranka's torque path: its first-order low-pass
  (``lowpass_filter.h``: :math:`y = g u + (1 - g) y_{last}`, :math:`g = T / (T + 1 / (2 \pi
  f_c))`, 100 Hz default), then its rate limiter (``rate_limiting.h``: the change from the last
  command clipped to :math:`\pm \dot\tau_{max} T`, 1000 N m/s), then the torque limits.
- :class:`T200Thrusters`: Blue Robotics T200s: each thrust the law asks for becomes an ESC
  command through the nominal inverse map at 16 V (the vehicle's software), rounded to the ESC's
  4-us resolution; the thruster delivers what the measured curve gives for that command at the
  run's supply (:mod:`flatloops.parameters.t200`: asymmetric, a dead band), through a first-order
  lag on the thrust. For a vehicle commanded in generalized forces (the planar AUV), the forces
  are first allocated to its four horizontal thrusters (the pseudo-inverse of their allocation
  matrix) and the delivered thrusts summed back.

The arithmetic is elementwise over a leading copies axis with constants computed once, so that a
batch of copies gives each copy's single run bitwise (:mod:`flatloops.runner.batch`); products
with matrices are summed in one order (no BLAS, whose summation order depends on the shapes).
The stages run in C (``flatloops/native/actuator_stage.c``: a T200 stage cost 37 us a step in
NumPy, a few in C), their NumPy form here the reference and the fallback where no C compiler is
found (the tests hold the two bitwise equal; :func:`numpy_reference` selects it).
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from flatloops import native
from flatloops.errors import InvalidParameter
from flatloops.parameters import t200

_use_c = [True]


@contextmanager
def numpy_reference() -> Iterator[None]:
    """Stages made inside the block run their NumPy form (for comparisons)."""
    _use_c.append(False)
    try:
        yield
    finally:
        _use_c.pop()


_P = ctypes.c_void_p
_SIGNATURES = {
    "lag": [ctypes.c_int, ctypes.c_int, _P, _P, _P, _P, ctypes.c_double, ctypes.c_int, _P],
    "franka": [ctypes.c_int, ctypes.c_int, _P, _P, _P, _P, ctypes.c_double, ctypes.c_double, ctypes.c_double,
               ctypes.c_int, _P],
    "t200": [ctypes.c_int, ctypes.c_int, ctypes.c_int, _P, _P, _P, _P, _P, _P, _P, ctypes.c_int, _P, _P,
             ctypes.c_int, _P, _P, ctypes.c_int, ctypes.c_double, ctypes.c_double, ctypes.c_double,
             ctypes.c_int, _P],
}


def _library():
    """The C stages (their argument types set), or None where they cannot be had."""
    lib = native.load("actuator_stage")
    if lib is not None and not getattr(lib, "_typed", False):
        for name, types in _SIGNATURES.items():
            function = getattr(lib, f"flatloops_stage_{name}")
            function.argtypes, function.restype = types, None
        lib._typed = True
    return lib


def _address(array: np.ndarray | None):
    return None if array is None else array.ctypes.data


def _positive(name: str, value: float, unit: str) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise InvalidParameter(f"{name} {value!r} {unit} is not allowed: it must be a finite number > 0")
    return float(value)


class Stage:
    """The state of an actuator model over ``copies`` runs (its ``stage`` method makes it): call it
    with the commands of the active copies (a row each) and their index (a slice or an array of
    copy numbers); it returns what their plants receive."""

    def __init__(self, copies: int, m: int):
        self.last = np.zeros((copies, m))  #: the last applied (or delivered) value per copy
        self.started = False
        self.copies = copies
        self.c = _library() if _use_c[-1] else None  #: the C stages, or None: the NumPy form
        self._io: dict[int, native.Buffers] = {}  # per number of rows: the command and output buffers

    def __call__(self, u: np.ndarray, rows) -> np.ndarray:
        settle = not self.started
        self.started = True
        if self.c is not None:
            k = len(u)
            io = self._io.get(k)
            if io is None:  # the plant receives as many inputs as the law commands
                io = self._io[k] = native.Buffers([u.shape, u.shape])
            np.copyto(io.arrays[0], u)
            index = None
            if not (isinstance(rows, slice) and rows == slice(None)):
                index = np.ascontiguousarray(np.arange(self.copies)[rows], dtype=np.int64)
            self.in_c(k, u.shape[1], io.addresses[0], _address(index), int(settle), io.addresses[1])
            return io.arrays[1].copy()
        if settle:
            self.last[rows] = self.settle(u)
        out, self.last[rows] = self.next(u, self.last[rows])
        return out

    def in_c(self, k: int, m: int, u: int, index: int | None, settle: int, out: int) -> None:
        """A call by the C stage, on ``k`` rows of ``m`` commands at address ``u`` (``index``:
        the copies' numbers, None for all in order), into ``out``."""
        raise NotImplementedError

    def settle(self, u: np.ndarray) -> np.ndarray:
        """The state of a stage that has long held ``u``."""
        raise NotImplementedError

    def next(self, u: np.ndarray, last: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The applied input for commands ``u`` from the state ``last``, and the next state."""
        raise NotImplementedError


def _clip(u: np.ndarray, limits: np.ndarray) -> np.ndarray:
    return np.minimum(np.maximum(u, -limits), limits)


@dataclass(frozen=True)
class MotorLag:
    """A first-order motor lag with time constant ``tau`` [s] behind torque limits ``limits``
    [N m] (per input)."""

    tau: float
    limits: tuple[float, ...]

    def __post_init__(self):
        _positive("motor time constant", self.tau, "s")
        for x in self.limits:
            _positive("torque limit", x, "N m")

    def stage(self, copies: int, m: int, period: float) -> Stage:
        return _LagStage(copies, m, -math.expm1(-period / self.tau), np.array(self.limits, float))


class _LagStage(Stage):
    def __init__(self, copies, m, a, limits):
        super().__init__(copies, m)
        self.a, self.limits = a, limits
        self._last, self._limits = self.last.ctypes.data, limits.ctypes.data

    def settle(self, u):
        return _clip(u, self.limits)

    def next(self, u, last):
        out = last + self.a * (_clip(u, self.limits) - last)
        return out, out

    def in_c(self, k, m, u, index, settle, out):
        self.c.flatloops_stage_lag(k, m, u, self._last, index, self._limits, self.a, settle, out)


@dataclass(frozen=True)
class FrankaTorqueInterface:
    """libfranka's torque commands (module docstring): low-pass at ``cutoff`` [Hz], rate limit
    ``rate_limit`` [N m/s], torque limits ``limits`` [N m]."""

    limits: tuple[float, ...]
    cutoff: float = 100.0
    rate_limit: float = 1000.0

    def __post_init__(self):
        _positive("low-pass cutoff", self.cutoff, "Hz")
        _positive("torque rate limit", self.rate_limit, "N m/s")

    def stage(self, copies: int, m: int, period: float) -> Stage:
        gain = period / (period + 1.0 / (2.0 * math.pi * self.cutoff))
        return _FrankaStage(copies, m, gain, self.rate_limit * period, np.array(self.limits, float))


class _FrankaStage(Stage):
    def __init__(self, copies, m, gain, step, limits):
        super().__init__(copies, m)
        self.gain, self.keep, self.step, self.limits = gain, 1.0 - gain, step, limits
        self._last, self._limits = self.last.ctypes.data, limits.ctypes.data

    def settle(self, u):
        return _clip(u, self.limits)

    def next(self, u, last):
        filtered = self.gain * u + self.keep * last
        out = _clip(last + _clip(filtered - last, self.step), self.limits)
        return out, out

    def in_c(self, k, m, u, index, settle, out):
        self.c.flatloops_stage_franka(k, m, u, self._last, index, self._limits, self.gain, self.keep,
                                      self.step, settle, out)


#: the thrust lag's default [s]: between MarineGym's 0.01 s (on the rotor speed, which the thrust
#: follows squared) and uuv_simulator's 0.05 s (for the much larger RexROV's thrusters)
THRUST_LAG = 0.03


@dataclass(frozen=True)
class T200Thrusters:
    """T200 thrusters (module docstring).

    Attributes:
        voltage: the supply [V], 10-20 (the table's curves, interpolated linearly between them).
        tau: the time constant of the thrust's lag [s] (no measured value is public:
            :data:`THRUST_LAG`).
        allocation: B of tau = B f when the law commands generalized forces (rows: forces, columns:
            thrusters), None when it commands the thrusts themselves.
    """

    voltage: float = 16.0
    tau: float = THRUST_LAG
    allocation: tuple[tuple[float, ...], ...] | None = None

    def __post_init__(self):
        lo, hi = t200.VOLTAGES[0], t200.VOLTAGES[-1]
        if not (isinstance(self.voltage, (int, float)) and lo <= self.voltage <= hi):
            shown = f"{self.voltage:g}" if isinstance(self.voltage, (int, float)) else repr(self.voltage)
            raise InvalidParameter(f"T200 supply {shown} V is not allowed: the measured curves "
                                   f"span {lo:g}-{hi:g} V")
        _positive("thruster time constant", self.tau, "s")

    def stage(self, copies: int, m: int, period: float) -> Stage:
        thrusters = m if self.allocation is None else len(self.allocation[0])
        return _ThrusterStage(copies, thrusters, self, -math.expm1(-period / self.tau))

    def delivered(self, command: np.ndarray) -> np.ndarray:
        """The thrust [N] the curve at :attr:`voltage` gives for ESC commands ``command`` [us]."""
        return np.interp(command, _PWM, curve(self.voltage))


_PWM = np.array(t200.PWM, float)


def curve(voltage: float) -> np.ndarray:
    """The measured thrust [N] at every command of the table at ``voltage`` [V] (linear between
    the table's supplies)."""
    volts = t200.VOLTAGES
    if voltage in volts:
        return np.array(t200.thrust_kgf(voltage)) * t200.KGF
    upper = next(i for i, v in enumerate(volts) if v > voltage)
    v0, v1 = volts[upper - 1], volts[upper]
    w = (voltage - v0) / (v1 - v0)
    return ((1 - w) * np.array(t200.thrust_kgf(v0)) + w * np.array(t200.thrust_kgf(v1))) * t200.KGF


def _inverse_16v():
    """The 16 V curve's forward and reverse branches outside the dead band, as (thrust [N] >= 0,
    command [us]) with thrust strictly increasing (it is, at 16 V: tested)."""
    f = curve(16.0)
    forward = _PWM >= t200.PWM_NEUTRAL
    start = np.flatnonzero(forward & (f == 0))[-1]  # the band's upper edge, 1528 us
    end = np.flatnonzero((~forward) & (f == 0))[0]  # its lower edge, 1472 us
    fwd = (np.ascontiguousarray(f[start:]), np.ascontiguousarray(_PWM[start:]))
    rev = (np.ascontiguousarray(-f[: end + 1][::-1]), np.ascontiguousarray(_PWM[: end + 1][::-1]))
    return fwd, rev


_FORWARD, _REVERSE = _inverse_16v()


def nominal_command(thrust: np.ndarray) -> np.ndarray:
    """The ESC command [us] for ``thrust`` [N] by the nominal 16 V inverse map (elementwise),
    rounded to 4 us: 1500 for no thrust, the band's edges for the smallest thrusts."""
    thrust = np.asarray(thrust, float)
    fwd = np.interp(thrust, *_FORWARD)
    rev = np.interp(-thrust, *_REVERSE)
    neutral = float(t200.PWM_NEUTRAL)
    exact = np.where(thrust > 0, fwd, np.where(thrust < 0, rev, neutral))
    return neutral + t200.PWM_STEP * np.round((exact - neutral) / t200.PWM_STEP)


class _ThrusterStage(Stage):
    def __init__(self, copies, thrusters, model: T200Thrusters, a):
        super().__init__(copies, thrusters)
        self.a = a
        self.curve = curve(model.voltage)
        b = None if model.allocation is None else np.array(model.allocation, float)
        self.b = b
        self.split = None if b is None else np.ascontiguousarray(np.linalg.pinv(b))  # (thrusters, forces)
        if thrusters > 16:
            raise InvalidParameter(f"at most 16 thrusters, got {thrusters}")
        (fx, fy), (rx, ry) = _FORWARD, _REVERSE
        self._last = self.last.ctypes.data
        self._tables = (_address(self.split), _address(b), fx.ctypes.data, fy.ctypes.data, len(fx),
                        rx.ctypes.data, ry.ctypes.data, len(rx), _PWM.ctypes.data, self.curve.ctypes.data,
                        len(_PWM), float(t200.PWM_NEUTRAL), float(t200.PWM_STEP))

    def _target(self, u):
        thrust = u if self.split is None else _product(self.split, u)
        return np.interp(nominal_command(thrust), _PWM, self.curve)

    def settle(self, u):
        return self._target(u)

    def next(self, u, last):
        y = last + self.a * (self._target(u) - last)  # the thrusts
        return (y if self.b is None else _product(self.b, y)), y

    def in_c(self, k, m, u, index, settle, out):
        self.c.flatloops_stage_t200(k, m, self.last.shape[1], u, self._last, index, *self._tables, self.a,
                                    settle, out)


def _product(matrix: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``rows @ matrix.T``: the products elementwise, summed left to right from the first, in
    that order whatever the number of rows (BLAS's order, and a NumPy reduction's, depend on the
    shapes); the C stage sums them so too."""
    products = rows[:, None, :] * matrix[None, :, :]
    out = products[..., 0]
    for j in range(1, matrix.shape[1]):
        out = out + products[..., j]
    return out


ActuatorModel = MotorLag | FrankaTorqueInterface | T200Thrusters
