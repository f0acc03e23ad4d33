"""flatloops: flatness-based control in successive loops, benchmarked with MuJoCo in the loop."""

from flatloops import requirements as _requirements

_requirements.check()  # a MuJoCo, Pinocchio or NumPy too old: one line, before any of them loads

from flatloops.controllers import Controller, ControlOutput, Setup, SolverReport, SuccessiveLoops, SystemInfo
from flatloops.errors import (
    ControllerFailure,
    Divergence,
    DuplicateName,
    FlatloopsError,
    InvalidParameter,
    RunFailure,
    UnknownName,
)
from flatloops.method.gains import Gains
from flatloops.method.loops import lyapunov_gain_condition
from flatloops.runner.evaluation import evaluate
from flatloops.runner.metrics import Metrics, compute_metrics
from flatloops.runner.sim import Run, simulate
from flatloops.systems import SYSTEMS, System

__all__ = [
    "SYSTEMS",
    "ControlOutput",
    "Controller",
    "ControllerFailure",
    "Divergence",
    "DuplicateName",
    "FlatloopsError",
    "Gains",
    "InvalidParameter",
    "Metrics",
    "Run",
    "RunFailure",
    "Setup",
    "SolverReport",
    "SuccessiveLoops",
    "System",
    "SystemInfo",
    "UnknownName",
    "compute_metrics",
    "evaluate",
    "lyapunov_gain_condition",
    "simulate",
]


def _register_gymnasium_envs() -> None:
    """``flatloops/<System>-v0`` in Gymnasium's registry, when Gymnasium is installed."""
    from importlib.util import find_spec

    if find_spec("gymnasium") is not None:
        from flatloops.envs import register_envs

        register_envs()


_register_gymnasium_envs()
