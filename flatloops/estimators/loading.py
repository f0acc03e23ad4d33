"""Finding an estimator from what a user gives, as controllers are found
(:mod:`flatloops.controllers.loading`): a built-in name (:data:`ESTIMATORS`), ``module:attribute``,
an installed package's entry point of the group ``flatloops.estimators``, or the class itself.

.. code-block:: toml

    [project.entry-points."flatloops.estimators"]
    mine = "mypkg.est:MyEstimator"
"""

from __future__ import annotations

import importlib.metadata
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

from flatloops.controllers.loading import build_factory, factory_label, import_attribute
from flatloops.errors import InvalidParameter
from flatloops.registry import Registry

#: The built-in estimators: name -> class (called with an :class:`~flatloops.estimators.EstimatorSetup`).
ESTIMATORS: Registry[str, Callable] = Registry("estimator")
ENTRY_POINT_GROUP = "flatloops.estimators"
DEFAULT = "truth"  #: the estimator of every run unless told otherwise


@dataclass(frozen=True)
class EstimatorSpec:
    """A resolved estimator: its label in rows, what to call per run, the systems it supports.

    Attributes:
        label: its name in rows and tables.
        factory: called with an :class:`~flatloops.estimators.EstimatorSetup`, once per run.
        description: one line for listings.
        systems: the systems it declares it supports (None: every system).
        source: the text that resolves it again in another process, or None.
    """

    label: str
    factory: Callable
    description: str = ""
    systems: tuple[str, ...] | None = None
    source: str | None = None

    def case_fields(self) -> dict:
        """What a case names of it: ``estimator`` (the label), and ``estimator_source`` where the
        label alone does not resolve it (as :meth:`~flatloops.controllers.ControllerSpec.case_fields`)."""
        fields = {"estimator": self.label}
        if self.source is not None and self.source != self.label:
            fields["estimator_source"] = self.source
        return fields

    @property
    def truth(self) -> bool:
        """Whether it is ``truth``: the runner hands over the true state and reads no sensor."""
        return bool(getattr(self.factory, "truth", False))

    @property
    def parameters(self) -> dict:
        return dict(getattr(self.factory, "parameters", None) or {})

    def supports(self, system: str) -> bool:
        return self.systems is None or system in self.systems

    def check_system(self, system: str) -> None:
        if not self.supports(system):
            raise InvalidParameter(f"estimator {self.label!r} supports {', '.join(self.systems)}, "
                                   f"not {system!r}")

    def build(self, setup):
        """A fresh estimator for one run; its construction failing is a one-line error."""
        return build_factory(self.factory, setup, self.label, "estimator", "estimate(t, readings, u)")


def estimator_source(case: dict) -> str | None:
    """What resolves the estimator of a suite or sweep ``case`` (None: it names none), as
    :func:`~flatloops.controllers.loading.case_source` does the controller."""
    return case.get("estimator_source", case.get("estimator"))


def resolve_estimator(spec) -> EstimatorSpec:
    """The :class:`EstimatorSpec` of ``spec``: a name, ``module:attribute``, a class or factory,
    or a spec already."""
    if isinstance(spec, EstimatorSpec):
        return spec
    if spec is None:
        spec = DEFAULT
    if isinstance(spec, str):
        text = spec
        if not text.strip():
            raise InvalidParameter(f"estimator name is empty; {known_estimators()}")
        if text in ESTIMATORS:
            return _spec_of(ESTIMATORS.get(text), text, text, text)
        if ":" in text:
            return _spec_of(import_attribute(text, "estimator"), None, text, text)
        points = entry_point_estimators()
        if text in points:
            try:
                obj = points[text].load()
            except Exception as exc:
                raise InvalidParameter(f"estimator {text!r}: its entry point {points[text].value!r} fails to "
                                       f"load ({type(exc).__name__}: {exc})") from None
            return _spec_of(obj, None, text, text)
        raise InvalidParameter(f"unknown estimator {text!r}; {known_estimators()}")
    return _spec_of(spec, None, repr(spec))


def _spec_of(obj, label, shown: str, source: str | None = None) -> EstimatorSpec:
    label = factory_label(obj, label, shown, "estimator", ESTIMATORS, "estimate(t, readings, u)")
    systems = getattr(obj, "systems", None)
    return EstimatorSpec(label, obj, getattr(obj, "description", "") or "",
                         None if systems is None else tuple(systems), source)


def known_estimators() -> str:
    names = [*ESTIMATORS.keys(), *(n for n in entry_point_estimators() if n not in ESTIMATORS)]
    return f"known: {', '.join(names)}, or module:attribute of your own"


@cache
def entry_point_estimators() -> dict:
    return {ep.name: ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}
