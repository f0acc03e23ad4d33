r"""The controller interface: what a controller is given, and what it returns.

This module is the contract between flatloops and every controller it runs, built-in or yours.
A controller is a class (or any callable) that flatloops calls once per run with a
:class:`Setup`, and whose :meth:`Controller.step` it calls at every control instant:

.. code-block:: python

    from flatloops.controllers import Controller, ControlOutput

    class MyPD(Controller):
        name = "my-pd"

        def __init__(self, setup):
            super().__init__(setup)
            self.kp = setup.gains.k1 * setup.gains.k2     # [1/s^2]
            self.kd = setup.gains.k1 + setup.gains.k2     # [1/s]

        def step(self, t, x13, x46, ref):
            return -self.kp * (x13 - ref.p) - self.kd * (x46 - ref.v)

At the start of a run (``__init__``), a controller is given (:class:`Setup`):

- ``setup.system`` (:class:`SystemInfo`): name, dimension ``n``, the labels of states and
  inputs with units, the run's actuator limits [N m or N], the control period [s] and, for a
  vehicle with more thrusters than axes (the ROV), the thrust matrix ``input_matrix`` :math:`B`
  (:math:`\tau = B u`): with the limits, what an allocation of its own needs;
- ``setup.model``: the **nominal** model, built fresh for this run and never the plant:
  for the manipulators a :class:`~flatloops.models.PinocchioArm` (``.pin_model`` and
  ``.pin_data``, built from the same file as the plant), for the AUV an
  :class:`~flatloops.models.AUVModel` (``.params``: the Eq. 49-50 parameters); both expose
  :math:`f(x)`, :math:`g(x)` and :math:`u = g^{-1}(\dot x_{46} - f)` (``drift``,
  ``input_gain``, ``input_for``);
- ``setup.gains``: the flatness gains :math:`K_1, K_2` of the run (the system's defaults
  unless the user gave others), and ``setup.match``: whether the user asked for gains matched
  to the flatness poles (``--no-match`` turns it off);
- ``setup.reference_start``: the reference at t = 0 (a :class:`Reference` of vectors);
- ``setup.reference``: the whole reference, for controllers that plan: ``setup.reference(t)``
  at any t in ``[0, setup.reference.duration]`` (a time or an array of times), analytic and
  bitwise the ``ref`` that ``step`` receives at each control instant;
- ``setup.params``: the controller's own parameters as the user gave them (``--param``); a
  controller declares what it takes in ``parameters`` (:class:`Parameter`) and reads each with
  :meth:`Controller.param`, which applies the default and the check.

At each control instant :math:`t_k` (``step(t, x13, x46, ref)``):

- ``t``: time [s]; ``x13``, ``x46``: the *measured* state (noisy in the noise scenario),
  arrays of shape (n,); ``ref``: the reference :math:`(x_{13}^d, \dot x_{13}^d, \ddot
  x_{13}^d)` as ``ref.p``, ``ref.v``, ``ref.a``, each of shape (n,), analytic.
  A controller is never given the plant or MuJoCo's data (a test walks every object it can
  reach from its arguments).

It returns the input ``u`` (one entry per input, finite: shape (n,), the ROV's (8,)), either as
an array or as a
:class:`ControlOutput`, which may also carry diagnostics: the virtual control
:math:`x_{46}^*`, its time derivative, a Lyapunov value V, and named estimates (a disturbance,
parameters) that go into the recording. The runner records them and the
metrics that need them (``rms_e46``, ``V_floor``, ...) are computed from them; without them
those metrics are reported as absent (``null``), never invented.

Compute time. The runner times every call of ``step`` (CPU and wall); each row's ``compute``
says what the law cost per step and whether it kept up with its rate
(:mod:`flatloops.util.compute_time`). A controller that solves an optimisation problem may report
each solve's iterations and status in ``ControlOutput.solver``.

A controller may keep internal state (an integrator, an observer, an adaptive estimate): it is
created fresh for every run, so ``__init__`` is its reset.

Subclassing :class:`Controller` is the documented way, not a requirement: any factory
``f(setup)`` whose result has ``step(t, x13, x46, ref)`` runs (it declares no parameters and is
batched copy by copy). ``x13`` and ``x46`` have ``len(setup.system.x13_labels)`` entries: n on
the rigid systems, 2n on the elastic arms (link angles, then rotor angles; their rates), while
``ref`` and ``u`` keep n.

Labels. Rows, tables, files and thresholds name a controller by one label: a built-in's name,
else the ``name`` set in the class's own body (never inherited), else ``module:qualname``,
however it was given (``module:attribute``, an entry point, the class to
:func:`~flatloops.runner.evaluation.evaluate`). A controller that raises
is one line with the time (exit code 3); ``FLATLOOPS_DEBUG=1`` or ``--debug`` adds its full
traceback (:mod:`flatloops.util.debug`).

Batches. The suite and sweeps step many copies of a system at once (:mod:`flatloops.runner.batch`).
They ask the controller class for :meth:`Controller.batch` over the copies' controllers; the
default, :class:`~flatloops.controllers.LoopedBatch`, calls each copy's ``step`` in turn, so
the per-run ``step`` is all a user writes. A class whose ``step`` is written elementwise can
say so with ``columns = True`` (and name its per-copy values in ``column_constants`` and
``column_state``): it is then
called once for all copies with states of shape (n, copies) (see
:mod:`flatloops.controllers.vectorised`; the built-in laws do so), and may return a bare array
of shape (n, copies) or a :class:`ControlOutput`. ``columns`` is read from the class's own body,
never inherited. Either way a batch must return, bitwise, what the loop over the copies would
(tested for every built-in): a columns step that raises where each copy's own step does not is
refused (``ColumnsMismatch``), and :func:`flatloops.testing.check_controller` compares the
batched path with single runs, which catches a step that is not elementwise.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from flatloops.controllers.output import ControlOutput
from flatloops.errors import InvalidParameter
from flatloops.method.gains import Gains
from flatloops.models.base import TriangularModel
from flatloops.trajectories.base import Reference
from flatloops.trajectories.preview import Preview, constant


@dataclass(frozen=True)
class SystemInfo:
    """What a controller may know of the system it controls.

    Attributes:
        name: the system's name (``arm``, ``auv``, ``ur5``, ``panda``).
        n: dimension of :math:`x_{13}`, :math:`x_{46}` and :math:`u`.
        x13_labels, x46_labels, u_labels: names with units, per axis.
        u_limits: the actuators' limits of this run, :math:`|u_i| \\le` ``u_limits[i]`` [N m
            or N] (MuJoCo's ctrlrange: the nominal plant's, or the saturation scenario's);
            ``inf`` where an actuator is unlimited. A controller may use them (anti-windup) or
            ignore them; the plant enforces them either way.
        control_period: time between control instants [s] (a zero-order hold in between).
        input_matrix: where the inputs are not one per axis (the ROV's eight thrusters for its
            six axes), :math:`B` of :math:`\tau = B u`, shape (n, inputs): column i is the
            body-frame force [N] and moment [N m] of one newton of thrust i (its position and
            axis; ``flatloops.parameters.rov``). With ``u_limits`` it is all an allocation
            needs. None where every input drives its own axis (:math:`B = I`).
    """

    name: str
    n: int
    x13_labels: tuple[str, ...]
    x46_labels: tuple[str, ...]
    u_labels: tuple[str, ...]
    u_limits: np.ndarray
    control_period: float
    input_matrix: np.ndarray | None = None


@dataclass(frozen=True)
class Setup:
    """What a controller is given at the start of a run (see the module docstring).

    Attributes:
        system: :class:`SystemInfo`.
        model: the nominal controller-side model (never the plant).
        gains: the run's flatness gains :math:`K_1, K_2` [1/s].
        reference_start: the reference at t = 0, vectors of shape (n,).
        match: whether gains should be matched to the flatness poles (built-ins do so).
        params: the controller's own parameters as the user gave them (``--param NAME=VALUE``),
            by name; a controller declares what it takes in :attr:`Controller.parameters` and
            reads them with :meth:`Controller.param`.
        reference: the whole reference of the run, for controllers that plan:
            ``reference(t)`` at any ``t`` in ``[0, reference.duration]`` [s] (a number or an
            array of times), analytic, bitwise the sample ``step`` receives at each control
            instant (:class:`~flatloops.trajectories.preview.Preview`). Outside a run (a setup
            made with :meth:`of` or :meth:`for_model`) it holds ``reference_start`` for all time.
    """

    system: SystemInfo
    model: TriangularModel
    gains: Gains
    reference_start: Reference
    match: bool = True
    params: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))
    reference: Preview | None = None

    def __post_init__(self):
        if self.reference is None:
            object.__setattr__(self, "reference", constant(self.reference_start))

    @classmethod
    def of(cls, system, model: TriangularModel | None = None, gains: Gains | None = None,
           rate: float = 1000.0, reference_start: Reference | None = None, match: bool = True,
           params: Mapping[str, float] | None = None) -> Setup:
        """A setup for ``system`` (a name or :class:`~flatloops.systems.System`) with its
        defaults: a fresh nominal model, its default gains, a reference at rest at zero."""
        from flatloops.systems import SYSTEMS

        sys_ = SYSTEMS.get(system) if isinstance(system, str) else system
        n = sys_.n
        zeros = np.zeros(n)
        return cls(
            system=system_info(sys_, rate),
            model=sys_.make_model() if model is None else model,
            gains=sys_.default_gains() if gains is None else gains,
            reference_start=Reference(zeros, zeros, zeros) if reference_start is None else reference_start,
            match=match,
            params=MappingProxyType(dict(params or {})),
        )


    @classmethod
    def for_model(cls, model: TriangularModel, gains: Gains, rate: float = 1000.0,
                  reference_start: Reference | None = None, match: bool = True) -> Setup:
        """A setup around ``model`` alone (a system described only by its dimension, with no
        input limits): for trying a law on a model outside any registered system."""
        n = model.n
        zeros = np.zeros(n)
        limits = np.full(n, np.inf)
        limits.setflags(write=False)
        info = SystemInfo("", n, tuple(f"x{i + 1}" for i in range(n)),
                          tuple(f"x{n + i + 1}" for i in range(n)), tuple(f"u{i + 1}" for i in range(n)),
                          limits, 1.0 / rate)
        return cls(info, model, gains,
                   Reference(zeros, zeros, zeros) if reference_start is None else reference_start, match)


def system_info(system, rate: float, u_limits=None) -> SystemInfo:
    """The :class:`SystemInfo` of :class:`~flatloops.systems.System` ``system`` at control
    rate ``rate`` [Hz]; ``u_limits``: the run's actuator limits (default: the nominal plant's)."""
    if u_limits is not None:
        limits = np.array(u_limits, float)
    else:
        limits = (np.full(len(system.u_labels), np.inf) if system.u_limits is None
                  else np.array(system.u_limits, float))
    limits.setflags(write=False)
    matrix = None
    if system.input_matrix is not None:
        matrix = np.array(system.input_matrix, float)
        matrix.setflags(write=False)
    return SystemInfo(system.name, system.n, system.x13_labels, system.x46_labels, system.u_labels,
                      limits, 1.0 / rate, matrix)


@dataclass(frozen=True)
class Parameter:
    """A parameter a controller declares in :attr:`Controller.parameters`.

    Attributes:
        unit: its unit, for help and errors.
        description: one line.
        default: its value when the user gives none: a number, or a function of the
            :class:`Setup` (defaults that follow the gains or the control period).
        check: a function of ``(value, setup)`` that returns None when the value is allowed,
            else what is allowed (a short phrase, e.g. ``"> 0"``). Default: > 0 and finite
            (for a word: one of ``choices``).
        choices: for a parameter whose value is a word (a solver's name), the words it may
            take on some system (its ``check`` narrows them per system); empty for a number.
    """

    unit: str
    description: str
    default: float | str | Callable[[Setup], float | str]
    check: Callable[[float, Setup], str | None] | None = None
    choices: tuple[str, ...] = ()

    def value(self, name: str, setup: Setup, checked: bool = True) -> float | str:
        """The run's value of this parameter (the user's, else the default), checked unless
        ``checked`` is False: a number, or a word for a parameter with ``choices``."""
        given = setup.params.get(name)
        raw = self.default(setup) if given is None and callable(self.default) else (
            self.default if given is None else given)
        if self.choices:
            value = str(raw)
            shown = repr(value)
            problem = (self.check or self._one_of)(value, setup) if checked else None
        else:
            try:
                value = float(raw)
            except (TypeError, ValueError):
                unit = f" [{self.unit}]" if self.unit else ""
                raise InvalidParameter(f"parameter {name} = {raw!r} is not allowed: it must be a "
                                       f"number{unit}") from None
            shown = f"{value:g} {self.unit}".rstrip()
            problem = (self.check or _positive)(value, setup) if checked else None
        if problem is not None:
            raise InvalidParameter(f"parameter {name} = {shown} is not allowed: it must be {problem}")
        return value

    def _one_of(self, value: str, setup: Setup) -> str | None:
        return None if value in self.choices else f"one of {', '.join(self.choices)}"


def _positive(value: float, setup: Setup) -> str | None:
    return None if np.isfinite(value) and value > 0 else "> 0 and finite"


class Controller:
    """Base of the controllers: keeps ``setup`` and defines :meth:`step`.

    Subclassing it is the documented way; any callable ``factory(setup)`` whose result has a
    ``step`` method works too.

    Attributes:
        name: its label in rows and tables (read from the class's own body, never inherited).
        description: one line for ``python -m bench --list``.
        systems: names of the systems it supports (None: every system).
    """

    name: str = ""
    description: str = ""
    systems: tuple[str, ...] | None = None
    #: whether ``python -m bench suite`` runs it when no ``--controllers`` are named (the MPC
    #: baselines have a suite of their own, results/suite-mpc, so the default one stays quick)
    in_default_suite: bool = True
    parameters: Mapping[str, Parameter] = MappingProxyType({})  #: what ``--param`` may set
    #: whether this class's ``step`` also takes columns (states of shape (n, copies)), which
    #: batches it in one call (:mod:`flatloops.controllers.vectorised`); read from the class's
    #: own body only, never inherited
    columns: bool = False
    column_constants: tuple[str, ...] = ()  #: per-copy constants a vectorised batch stacks
    column_state: tuple[str, ...] = ()  #: what ``step`` updates, stacked in a vectorised batch
    #: whether the runner keeps the ``estimates`` a step reports: a batch that keeps no
    #: recording sets it False on its vectorised prototype, and a law may then leave out an
    #: estimate that costs (``flatness-dob``'s input disturbance: a solve per copy); nothing
    #: else may depend on it
    report_estimates: bool = True

    def __init__(self, setup: Setup):
        self.setup = setup
        unknown = sorted(set(setup.params) - set(self.parameters))
        if unknown:
            allowed = ", ".join(self.parameters) or "none"
            raise InvalidParameter(f"controller {self.name or type(self).__name__!r} has no parameter "
                                   f"{unknown[0]!r}; it takes: {allowed}")

    @classmethod
    def refuse_system(cls, system: str) -> str | None:
        """Why this controller cannot run on the system named ``system``, in one line, or None
        (default: None; :attr:`systems` already names the supported ones). Asked before any run;
        a refused system is skipped by the suite and refused on a single run (an FMU whose inputs
        and outputs do not fit the system's, :mod:`~flatloops.controllers.fmu`)."""
        return None

    def param(self, name: str) -> float:
        """The value of declared parameter ``name`` for this run (the user's or the default)."""
        return self.parameters[name].value(name, self.setup)

    def step(self, t: float, x13: np.ndarray, x46: np.ndarray, ref: Reference) -> ControlOutput | np.ndarray:
        """The input at time ``t`` [s] for the measured state ``(x13, x46)`` and the
        reference sample ``ref``: a :class:`ControlOutput` or the input array alone."""
        raise NotImplementedError(f"{type(self).__name__} must define step(t, x13, x46, ref)")

    @classmethod
    def batch(cls, controllers: Sequence[Controller]):
        """A batched form of ``controllers`` (one per copy, all of this class): vectorised
        where the class declares ``columns`` (:mod:`flatloops.controllers.vectorised`), else
        the :class:`~flatloops.controllers.LoopedBatch` over the copies. Override for a batch of your own."""
        from flatloops.controllers.vectorised import batch_of

        return batch_of(controllers)
