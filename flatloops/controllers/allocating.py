"""The thrust allocation as an option of the built-in laws (``--param allocation=qp``).

On a system whose thrusters outnumber its axes (the ROV) a law computes the generalized force
and its model turns it into thrusts (:mod:`flatloops.method.allocation`): ``pinv``, the pseudo-inverse
clipped to the limits (the default), or ``qp``, the bounded least squares. On the other systems
every axis has its actuator and only ``pinv`` (which is then the identity) is allowed.
"""

from __future__ import annotations

from flatloops.controllers.base import Parameter
from flatloops.method.allocation import ALLOCATIONS


def _check(value: str, setup) -> str | None:
    methods = tuple(ALLOCATIONS.keys())
    if value not in methods:
        return f"one of {', '.join(methods)}"
    if value != "pinv" and not hasattr(setup.model, "with_allocation"):
        return f"pinv on {setup.system.name or 'this system'} (one actuator per axis: nothing to allocate)"
    return None


ALLOCATION = Parameter("", "thrust allocation: pinv (pseudo-inverse, clipped) or qp (bounded least squares "
                       "with DAQP); systems with more thrusters than axes (rov)", "pinv", _check,
                       choices=("pinv", "qp"))


def allocated_model(model, method: str):
    """``model`` with the allocation ``method`` (itself where it has none to choose)."""
    if hasattr(model, "with_allocation") and method != model.allocation_method:
        return model.with_allocation(method)
    return model
