r"""A co-simulation FMU (FMI 2.0 or 3.0) as a controller: ``--controller fmu:PATH.fmu``.

Simulink (``exportToFMU(..., 'FMUType', 'CS')``), OpenModelica (``buildModelFMU(...,
fmuType="cs")``) and Dymola export a controller so; FMPy (``pip install "flatloops[fmi]"``)
loads and steps it. The FMU is a controller like any other: the suite, sweeps, tuning,
``evaluate``, ``check-controller`` and entry points take it, its compute time is measured as
every controller's, and it is batched copy by copy (each copy its own instance).

**The variable convention** (names as Modelica and Simulink give array elements, 1-based):

=============  ==========  ===================================================================
name           causality   what
=============  ==========  ===================================================================
``x13[i]``     input       the measured configuration :math:`x_{1..3}` (2n entries on the
                           elastic arms: link angles, then rotor angles)
``x46[i]``     input       the measured stage-2 state :math:`x_{4..6}` (as many)
``p[i]``       input       the reference :math:`x_{13}^d` (n entries)
``v[i]``       input       its first time derivative
``a[i]``       input       its second time derivative
``j[i]``       input       its third (the elastic arms only: a four-stage law's input needs it)
``s[i]``       input       its fourth (the elastic arms only)
``u[j]``       output      the input, j = 1 .. the system's inputs (n; the ROV's 8)
any other      parameter   settable with ``--param NAME=V`` (Real/Float, Integer, Boolean)
=============  ==========  ===================================================================

An FMU declares only the inputs it uses; every other input name is refused, as is an FMU without
``u[1]`` .. ``u[m]`` for the system's m inputs, or with more, before the run (one line naming
what is missing). Parameters are checked against the model description: an unknown name, a
non-integer for an Integer or other than 0/1 for a Boolean is one line.

**The timing convention**: at each control instant :math:`t_k` the inputs are set, the outputs
are read as :math:`u(t_k)` (direct feedthrough, which FMI 2.0 and 3.0 allow before a step), then
``doStep(t_k, T)`` advances the FMU's own states over the control period T. A pass-through FMU
(``u = x13``) therefore gives the state of the same instant, and an FMU whose output is a state
set in ``doStep`` the state of the instant before (tests pin both).

**Instances**: an FMU is unzipped once per process, and its instances are reused from run to run
with ``reset()`` (FMPy's FMUs have crashed after about a thousand instantiations, and when their
library is freed: a library is loaded once per process and never freed). In a suite every run
is in a worker process, so an FMU that crashes its process costs that run its ``crashed`` row
only (:mod:`flatloops.runner.pool`).
"""

from __future__ import annotations

import atexit
import itertools
import os
import re
import shutil
from ctypes import c_double, c_uint
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from flatloops.controllers.base import Controller, Parameter
from flatloops.errors import InvalidParameter
from flatloops.util.reuse import Reuse

SCHEME = "fmu:"  #: the prefix of a controller given as an FMU's path
EXTRA = 'pip install "flatloops[fmi]"'
SOURCES = ("x13", "x46", "p", "v", "a", "j", "s")  #: the inputs' names, in the order of the convention
_ELEMENT = re.compile(r"^(x13|x46|p|v|a|j|s|u)\[(\d+)\]$")
#: the number types a parameter may have, FMI 2.0's and 3.0's
_NUMBERS = {"Real": "real", "Float64": "real", "Float32": "real", "Boolean": "boolean",
            **dict.fromkeys(("Integer", "Int8", "Int16", "Int32", "Int64", "UInt8", "UInt16", "UInt32",
                             "UInt64"), "integer")}


def _fmpy():
    try:
        import fmpy
    except ImportError:
        raise InvalidParameter(f"an FMU controller needs FMPy: {EXTRA}") from None
    return fmpy


@dataclass(frozen=True)
class FmuParameter:
    """One tunable parameter of an FMU: its value reference, kind (``real``, ``integer``,
    ``boolean``), FMI type name, start value, unit and description."""

    reference: int
    kind: str
    type_name: str
    start: float
    unit: str
    description: str


@dataclass(frozen=True)
class FmuInterface:
    """What flatloops reads of an FMU's model description, checked against the convention.

    Attributes:
        path: the ``.fmu`` file as given.
        fmi_version: ``"2.0"`` or ``"3.0"``.
        model_identifier: the co-simulation model identifier (its library's name).
        token: the GUID (FMI 2.0) or instantiation token (3.0).
        folder: where the FMU is unzipped (once per process).
        inputs: (source, index from 0, value reference) of every input it declares.
        outputs: the value references of ``u[1]`` .. ``u[m]``, in order.
        parameters: its settable parameters by name.
        once_per_process: the FMU says it can be instantiated only once per process
            (``canBeInstantiatedOnlyOncePerProcess``): each of its instances then runs in a
            process of its own (:mod:`flatloops.controllers.fmu_server`).
    """

    path: str
    fmi_version: str
    model_identifier: str
    token: str
    folder: str
    inputs: tuple[tuple[str, int, int], ...]
    outputs: tuple[int, ...]
    parameters: dict
    once_per_process: bool = False

    def check_for(self, entries: int, n: int, inputs: int, derivatives: int = 2) -> None:
        """Refuse a system with ``entries`` state entries per half, reference dimension ``n``,
        ``inputs`` inputs and a reference with ``derivatives`` time derivatives (2, or 4 on the
        elastic arms) that this FMU does not fit (one line naming what is wrong)."""
        shown = f"FMU {self.path!r}"
        needs = max((SOURCES.index(source) - 2 for source, _, _ in self.inputs), default=0)
        if needs > derivatives:
            raise InvalidParameter(f"{shown} reads the reference's derivative {needs}; this system's "
                                   f"reference has {derivatives}")
        if len(self.outputs) != inputs:
            raise InvalidParameter(f"{shown} has outputs u[1]..u[{len(self.outputs)}]; this system needs "
                                   f"u[1]..u[{inputs}]")
        for source, index, _ in self.inputs:
            size = entries if source in ("x13", "x46") else n
            if index >= size:
                raise InvalidParameter(f"{shown} has input {source}[{index + 1}]; this system's {source} has "
                                       f"{size} entries")


@cache
def _unzipped(path: str, mtime: int) -> str:
    """The folder ``path`` is unzipped into, once per process (removed at exit)."""
    folder = _fmpy().extract(path)
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    return folder


def read_interface(path: str) -> FmuInterface:
    """The :class:`FmuInterface` of the FMU at ``path``, checked: a co-simulation FMU of FMI 2.0
    or 3.0 whose variables follow the convention (module docstring)."""
    fmpy = _fmpy()
    if not os.path.isfile(path):
        raise InvalidParameter(f"FMU {path!r} does not exist (--controller fmu:PATH.fmu)")
    try:
        description = fmpy.read_model_description(path)
    except Exception as exc:
        raise InvalidParameter(f"FMU {path!r}: its model description does not read "
                               f"({type(exc).__name__}: {exc})") from None
    version = description.fmiVersion
    if version not in ("2.0", "3.0"):
        raise InvalidParameter(f"FMU {path!r} is FMI {version}; flatloops runs FMI 2.0 and 3.0")
    if description.coSimulation is None:
        raise InvalidParameter(f"FMU {path!r} has no co-simulation interface (export it as CS, not ME)")
    inputs, outputs, parameters = [], {}, {}
    for variable in description.modelVariables:
        match = _ELEMENT.match(variable.name)
        if variable.causality == "input":
            if not match or match[1] == "u":
                raise InvalidParameter(f"FMU {path!r} has input {variable.name!r}; the inputs are "
                                       f"{', '.join(f'{s}[i]' for s in SOURCES)}")
            inputs.append((match[1], int(match[2]) - 1, variable.valueReference))
        elif variable.causality == "output" and match and match[1] == "u":
            outputs[int(match[2])] = variable.valueReference
        elif variable.causality == "parameter" and variable.variability in ("fixed", "tunable"):
            kind = _NUMBERS.get(variable.type)
            if kind is not None:
                start = variable.start if variable.start is not None else 0.0
                start = float(start in ("true", True, "1")) if kind == "boolean" else float(start)
                parameters[variable.name] = FmuParameter(variable.valueReference, kind, variable.type, start,
                                                         variable.unit or "", variable.description or "")
    if not outputs:
        raise InvalidParameter(f"FMU {path!r} has no output u[1]; a controller FMU outputs u[1]..u[m]")
    missing = [j for j in range(1, max(outputs) + 1) if j not in outputs]
    if missing:
        raise InvalidParameter(f"FMU {path!r} lacks output u[{missing[0]}] (it has "
                               f"{', '.join(f'u[{j}]' for j in sorted(outputs))})")
    for source, index, _ in inputs:
        if index < 0:
            raise InvalidParameter(f"FMU {path!r} has input {source}[0]; indices start at 1")
    return FmuInterface(path, version, description.coSimulation.modelIdentifier,
                        description.guid if version == "2.0" else description.instantiationToken,
                        _unzipped(os.path.abspath(path), os.stat(path).st_mtime_ns), tuple(inputs),
                        tuple(outputs[j] for j in sorted(outputs)), parameters,
                        bool(description.coSimulation.canBeInstantiatedOnlyOncePerProcess))


def _check(parameter: FmuParameter):
    def check(value: float, setup) -> str | None:
        if not np.isfinite(value):
            return "finite"
        if parameter.kind == "integer" and value != int(value):
            return f"an integer (the FMU's {parameter.type_name})"
        if parameter.kind == "boolean" and value not in (0.0, 1.0):
            return "0 or 1 (the FMU's Boolean)"
        return None
    return check


class _Instance:
    """One instantiated FMU, reused from run to run with ``reset()``; its inputs and outputs
    through preallocated buffers."""

    def __init__(self, interface: FmuInterface):
        _fmpy()
        self.interface, self.version = interface, interface.fmi_version
        name = f"flatloops{id(self)}"
        if self.version == "2.0":
            from fmpy.fmi2 import FMU2Slave

            self.fmu = FMU2Slave(guid=interface.token, unzipDirectory=interface.folder,
                                 modelIdentifier=interface.model_identifier, instanceName=name)
        else:
            from fmpy.fmi3 import FMU3Slave

            self.fmu = FMU3Slave(guid=interface.token, unzipDirectory=interface.folder,
                                 modelIdentifier=interface.model_identifier, instanceName=name)
        self.fmu.instantiate()
        self.fresh = True
        k, m = len(interface.inputs), len(interface.outputs)
        self.in_refs = (c_uint * k)(*(ref for _, _, ref in interface.inputs))
        self.in_values = (c_double * k)()
        self.in_view = np.frombuffer(self.in_values, dtype=np.float64)
        self.out_refs = (c_uint * m)(*interface.outputs)
        self.out_values = (c_double * m)()
        self.out_view = np.frombuffer(self.out_values, dtype=np.float64)

    def start(self, values: dict[str, float]) -> None:
        """Reset (unless new), set the parameters ``values`` (name -> value), initialize at t = 0."""
        fmu = self.fmu
        if not self.fresh:
            fmu.reset()
        self.fresh = False
        for name, value in values.items():
            p = self.interface.parameters[name]
            if self.version == "2.0":
                setter = {"real": fmu.setReal, "integer": fmu.setInteger, "boolean": fmu.setBoolean}[p.kind]
            else:
                setter = {"real": fmu.setFloat32 if p.type_name == "Float32" else fmu.setFloat64,
                          "integer": getattr(fmu, f"set{p.type_name}"), "boolean": fmu.setBoolean}[p.kind]
            setter([p.reference], [bool(value) if p.kind == "boolean" else
                                   int(value) if p.kind == "integer" else float(value)])
        if self.version == "2.0":
            fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode() if self.version == "2.0" else fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()

    def exchange(self, inputs: np.ndarray) -> np.ndarray:
        """Set the inputs, read the outputs (a copy)."""
        self.in_view[:] = inputs
        fmu, k, m = self.fmu, len(self.in_view), len(self.out_view)
        if self.version == "2.0":
            if k:
                fmu.fmi2SetReal(fmu.component, self.in_refs, k, self.in_values)
            fmu.fmi2GetReal(fmu.component, self.out_refs, m, self.out_values)
        else:
            if k:
                fmu.fmi3SetFloat64(fmu.component, self.in_refs, k, self.in_values, k)
            fmu.fmi3GetFloat64(fmu.component, self.out_refs, m, self.out_values, m)
        return self.out_view.copy()

    def advance(self, t: float, period: float) -> None:
        self.fmu.doStep(t, period)


#: per FMU (its folder), its instances, reused from run to run
INSTANCES: dict[str, Reuse[_Instance]] = {}
#: whether this process is an FMU's own server (flatloops.controllers.fmu_server)
SERVING = False
#: per FMU path, the numbers of its server processes (one per instance alive at once)
_SLOTS: dict[str, Reuse[int]] = {}


def _isolated(interface: FmuInterface, setup, owner: object):
    """A controller of ``interface``'s FMU run in a server process of its own (one per instance
    alive at once, reused from run to run: the slot is free again when ``owner`` is collected),
    over the protocol of :mod:`flatloops.controllers.remote`."""
    import shlex
    import sys

    from flatloops.controllers.remote import remote_class

    path = os.path.abspath(interface.path)
    slots = _SLOTS.setdefault(path, Reuse(itertools.count().__next__))
    slot = slots.take(owner)
    spec = (f"process:{shlex.quote(sys.executable)} -m flatloops.controllers.fmu_server {shlex.quote(path)} "
            f"--slot {slot}")
    return remote_class(spec)(setup)


class FmuController(Controller):
    """The base of every FMU's controller class (:func:`fmu_controller` makes one per FMU)."""

    interface: FmuInterface

    @classmethod
    def refuse_system(cls, system: str) -> str | None:
        from flatloops.systems import SYSTEMS

        s = SYSTEMS.get(system)
        try:
            cls.interface.check_for(len(s.x13_labels), s.n, len(s.u_labels), s.stages)
        except InvalidParameter as exc:
            return str(exc)
        return None

    def __init__(self, setup):
        super().__init__(setup)
        interface = self.interface
        info = setup.system
        self.remote = None
        if interface.once_per_process and not SERVING:  # an instance per process: each its own
            self.remote = _isolated(interface, setup, self)
            return
        self.entries = len(info.x13_labels)
        self.derivatives = len(setup.reference_start) - 1
        interface.check_for(self.entries, info.n, len(info.u_labels), self.derivatives)
        self.period = info.control_period
        pool = INSTANCES.setdefault(interface.folder, Reuse(lambda: _Instance(interface)))
        self.instance = pool.take(self)
        self.instance.start({name: self.param(name) for name in self.parameters})
        #: where each input is in the stacked (x13, x46, p, v, a) of a step
        offsets = {"x13": 0, "x46": self.entries,
                   **{name: 2 * self.entries + i * info.n for i, name in enumerate(SOURCES[2:])}}
        self.take = np.array([offsets[s] + i for s, i, _ in interface.inputs], dtype=int)

    def step(self, t, x13, x46, ref):
        if self.remote is not None:
            return self.remote.step(t, x13, x46, ref)
        stacked = np.concatenate([x13, x46, *ref])
        u = self.instance.exchange(stacked[self.take])
        self.instance.advance(t, self.period)
        return u


def fmu_controller(path: str) -> type[FmuController]:
    """The controller class of the FMU at ``path`` (one per path and file version in a process):
    labelled ``fmu:PATH``, its parameters those of the model description."""
    return _controller_class(path, os.path.abspath(path), os.stat(path).st_mtime_ns if os.path.isfile(path)
                             else 0)


@cache
def _controller_class(path: str, absolute: str, mtime: int) -> type[FmuController]:
    interface = read_interface(path)
    parameters = {name: Parameter(p.unit, p.description or f"the FMU's {p.type_name} {name}", p.start,
                                  check=_check(p)) for name, p in interface.parameters.items()}
    return type("FmuController", (FmuController,), {
        "name": f"{SCHEME}{path}", "description": f"the FMI {interface.fmi_version} co-simulation FMU {path}",
        "interface": interface, "parameters": parameters, "__module__": __name__,
        "__qualname__": f"FmuController[{Path(path).name}]"})
