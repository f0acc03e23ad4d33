"""Finding a controller from what a user gives: a built-in name, an installed package's entry
point, ``module:attribute``, or the factory itself.

Resolution order for a string: the built-in registry :data:`CONTROLLERS`; then a scheme of
:data:`SCHEMES` (``fmu:PATH.fmu``, an FMI co-simulation FMU); then ``module:attribute``
when the string has a colon (the module is imported from the current folder first, then the
environment); then the entry points of the group ``flatloops.controllers``, which installed
packages declare in their ``pyproject.toml``:

.. code-block:: toml

    [project.entry-points."flatloops.controllers"]
    mine = "mypkg.ctrl:MyController"

Every failure is an :class:`~flatloops.errors.InvalidParameter` whose one-line message names the
spec and what went wrong.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

from flatloops.errors import InvalidParameter
from flatloops.registry import Registry
from flatloops.util.interrupts import noting_interrupts, users_interrupt

#: The built-in controllers: name -> class (called with a :class:`~flatloops.controllers.Setup`).
CONTROLLERS: Registry[str, Callable] = Registry("controller")
#: the entry-point group under which an installed package registers controllers
ENTRY_POINT_GROUP = "flatloops.controllers"
#: Controllers given as ``SCHEME:TARGET`` that are not Python objects: scheme -> a function of the
#: target that returns the factory (``fmu:PATH.fmu``, :mod:`flatloops.controllers.fmu`). Looked
#: up before ``module:attribute``, so that a scheme is never read as a module's name.
SCHEMES: Registry[str, Callable[[str], Callable]] = Registry("controller scheme")


@dataclass(frozen=True)
class ControllerSpec:
    """A resolved controller: what to call for each run and how to label its rows.

    Attributes:
        label: the name rows, tables and file names use (the spec as the user gave it).
        factory: called with a :class:`~flatloops.controllers.Setup`, once per run.
        description: one line for listings.
        systems: the systems it declares it supports (None: every system).
        source: the text that resolves it again in another process (a built-in or entry-point
            name, ``module:attribute``), or None for a factory given as an object.

    The label is one per controller, however it is named: a built-in's registry name, else the
    ``name`` the class sets in its own body (never an inherited one), else ``module:qualname``,
    so that ``--controller mypkg:MyController``, its entry point and ``evaluate(MyController)``
    give rows that join.
    """

    label: str
    factory: Callable
    description: str = ""
    systems: tuple[str, ...] | None = None
    source: str | None = None

    def case_fields(self) -> dict:
        """What a case names of it: ``controller`` (the label), and ``controller_source`` where
        the label alone does not resolve it (a class named other than its spec)."""
        fields = {"controller": self.label}
        if self.source is not None and self.source != self.label:
            fields["controller_source"] = self.source
        return fields

    def check_system(self, system: str) -> None:
        """Refuse ``system`` when the controller declares it does not support it, or its class
        refuses it (:meth:`~flatloops.controllers.Controller.refuse_system`)."""
        if self.systems is not None and system not in self.systems:
            raise InvalidParameter(f"controller {self.label!r} supports {', '.join(self.systems)}, "
                                   f"not {system!r}")
        problem = self._refusal(system)
        if problem:
            raise InvalidParameter(problem)

    def supports(self, system: str) -> bool:
        return (self.systems is None or system in self.systems) and not self._refusal(system)

    def _refusal(self, system: str) -> str | None:
        refuse = getattr(self.factory, "refuse_system", None)
        return refuse(system) if callable(refuse) else None

    @property
    def parameters(self) -> dict:
        """The parameters its class declares (``Controller.parameters``; {} for a factory that
        declares none)."""
        return dict(getattr(self.factory, "parameters", None) or {})

    def own_parameters(self, params: dict) -> dict:
        """Those of ``params`` (name -> value) that it declares."""
        declared = self.parameters
        return {name: value for name, value in params.items() if name in declared}

    def build(self, setup):
        """A fresh controller for one run; its construction failing is a one-line error."""
        return build_factory(self.factory, setup, self.label, "controller", "step(t, x13, x46, ref)")


def build_factory(factory, setup, label: str, kind: str, method: str):
    """``factory(setup)``, the ``kind`` labelled ``label`` ("controller" or "estimator") for one
    run: its construction failing is a one-line error, as is an object without its ``method`` or a
    parameter of ``setup.params`` it does not declare (a subclass of the base class refuses them
    itself; any other factory here)."""
    try:
        with noting_interrupts():  # the user's Ctrl-C, told from the factory's own raise
            built = factory(setup)
    except InvalidParameter:
        raise
    except BaseException as exc:  # SystemExit, GeneratorExit, its own KeyboardInterrupt too
        if users_interrupt(exc):
            raise
        from flatloops.util import debug

        debug.show(exc, f"{kind} {label!r} failed to start")
        raise InvalidParameter(f"{kind} {label!r} failed to start: {type(exc).__name__}: {exc}") from None
    if not callable(getattr(built, method.split("(")[0], None)):
        raise InvalidParameter(f"{kind} {label!r} built a {type(built).__name__}, which has no {method} "
                               "method")
    declared = getattr(built, "parameters", None) or {}
    unknown = sorted(set(setup.params) - set(declared))
    if unknown:
        raise InvalidParameter(f"{kind} {label!r} has no parameter {unknown[0]!r}; "
                               f"it takes: {', '.join(declared) or 'none'}")
    return built


def declared_parameters(specs: list[ControllerSpec]) -> str:
    """``smc: boundary_layer, switching_gain; flatness: none``: what each of ``specs`` declares,
    for error messages."""
    return "; ".join(f"{spec.label}: {', '.join(spec.parameters) or 'none'}" for spec in specs)


def check_parameters(specs: list[ControllerSpec], systems: list[str], params: dict) -> None:
    """Refuse, before any run, a parameter that none of ``specs`` declares (one line naming it
    and what each declares) or a value a controller's own check refuses on a system it runs on:
    the suite and sweeps give each controller the parameters it declares."""
    for name in params:
        if not any(name in spec.parameters for spec in specs):
            raise InvalidParameter(f"no controller given has parameter {name!r} "
                                   f"({declared_parameters(specs)})")
    for spec in specs:
        own = spec.own_parameters(params)
        for system in systems if own else ():
            problem = parameter_problem(spec, system, own) if spec.supports(system) else None
            if problem:
                raise InvalidParameter(problem)


def parameter_problem(spec: ControllerSpec, system: str, params: dict) -> str | None:
    """Why ``params`` (names ``spec`` declares) cannot run on ``system``, or None: each value
    checked by the parameter's own check on the system's default setup."""
    from flatloops.controllers.base import Setup

    setup = Setup.of(system, params=params)
    for name in params:
        try:
            spec.parameters[name].value(name, setup)
        except InvalidParameter as exc:
            return f"controller {spec.label!r}: {exc}"
    return None


def resolve(spec) -> ControllerSpec:
    """The :class:`ControllerSpec` of ``spec``: a name, ``module:attribute``, a factory, or a
    :class:`ControllerSpec` already."""
    if isinstance(spec, ControllerSpec):
        return spec
    if isinstance(spec, str):
        return _resolve_text(spec)
    return _spec_of(spec, None, repr(spec))


def _resolve_text(text: str) -> ControllerSpec:
    if not text.strip():
        raise InvalidParameter(f"controller name is empty; {known_controllers()}")
    entry_points = entry_point_controllers()
    if text in CONTROLLERS:
        if text in entry_points:
            raise InvalidParameter(
                f"controller {text!r} is built in and also an entry point of {entry_points[text].value!r}; "
                "rename the entry point")
        return _spec_of(CONTROLLERS.get(text), text, text, text)
    scheme, colon, target = text.partition(":")
    if colon and scheme in SCHEMES:
        return _spec_of(SCHEMES.get(scheme)(target), text, text, text)
    if ":" in text:
        return _spec_of(import_attribute(text), None, text, text)
    if text in entry_points:
        target = entry_points[text]
        try:
            obj = target.load()
        except Exception as exc:
            raise InvalidParameter(f"controller {text!r}: its entry point {target.value!r} fails to load "
                                   f"({type(exc).__name__}: {exc})") from None
        return _spec_of(obj, None, text, text)
    raise InvalidParameter(f"unknown controller {text!r}; {known_controllers()}")


def own_name(obj) -> str:
    """The ``name`` a class sets in its own body ('' when it only inherits one: a subclass of a
    built-in is another controller, and must not label its rows as that built-in's); for any
    other factory its ``name`` attribute, if any."""
    if isinstance(obj, type):
        return obj.__dict__.get("name", "") or ""
    return getattr(obj, "name", "") or ""


def case_source(case: dict) -> str:
    """What resolves the controller of a suite or sweep ``case`` (see :meth:`ControllerSpec.case_fields`)."""
    return case.get("controller_source", case["controller"])


def known_controllers() -> str:
    """``known: ...``: the names a spec may take, for messages."""
    names = [*CONTROLLERS.keys(), *(n for n in entry_point_controllers() if n not in CONTROLLERS)]
    return f"known: {', '.join(names)}, or module:attribute of your own"


def import_attribute(text: str, kind: str = "controller"):
    """The object ``module:attribute`` names (the module imported from the current folder first);
    a failure is one line naming the ``kind`` of thing asked for."""
    module_name, _, attribute = text.partition(":")
    if not module_name or not attribute:
        raise InvalidParameter(f"{kind} {text!r} is not of the form module:attribute")
    if os.getcwd() not in sys.path and "" not in sys.path:
        sys.path.insert(0, os.getcwd())  # the current folder, as `python -m` would have it
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:
        raise InvalidParameter(
            f"{kind} {text!r}: cannot import module {module_name!r} ({type(exc).__name__}: {exc})"
        ) from None
    obj = module
    for part in attribute.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise InvalidParameter(
                f"{kind} {text!r}: module {module_name!r} has no attribute {attribute!r}") from None
    return obj


def factory_label(obj, label: str | None, shown: str, kind: str, registry: Registry, method: str) -> str:
    """The label of factory ``obj`` (a ``kind``, "controller" or "estimator", given as ``shown``),
    checked: callable, a class with its ``method`` (e.g. ``step(t, x13, x46, ref)``), and not named
    as a built-in of ``registry`` it is not (its rows would join the built-in's); ``label``: the
    one it is known by, else its own name or ``module:qualname``."""
    article = "an" if kind[0] in "aeiou" else "a"
    if not callable(obj):
        raise InvalidParameter(f"{kind} {shown!r} is a {type(obj).__name__}, not {article} {kind}; give "
                               f"{article} {kind.capitalize()} subclass or a factory(setup)")
    if isinstance(obj, type) and not callable(getattr(obj, method.split("(")[0], None)):
        raise InvalidParameter(f"{kind} {shown!r} is the class {obj.__name__}, which has no {method} method")
    if label is None:
        label = own_name(obj) or f"{obj.__module__}:{obj.__qualname__}"
        if label in registry and registry.get(label) is not obj:
            raise InvalidParameter(f"{kind} {shown!r} is named {label!r}, the name of a built-in {kind}; "
                                   "give it another name (its rows would join the built-in's)")
    return label


def _spec_of(obj, label: str | None, shown: str, source: str | None = None) -> ControllerSpec:
    label = factory_label(obj, label, shown, "controller", CONTROLLERS, "step(t, x13, x46, ref)")
    systems = getattr(obj, "systems", None)
    return ControllerSpec(label, obj, getattr(obj, "description", "") or "", None if systems is None
                          else tuple(systems), source)


@cache
def entry_point_controllers() -> dict[str, importlib.metadata.EntryPoint]:
    """The controllers installed packages register under :data:`ENTRY_POINT_GROUP`, by name."""
    return {ep.name: ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}
