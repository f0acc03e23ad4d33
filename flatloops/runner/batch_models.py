r"""The models a physics batch steps its copies on: one model, a model per copy, or one model
with per-copy values of the fields in which the copies' models differ.

A :class:`mujoco.batch.Batch` runs each simulation on the batch's model, on a model of the
caller's (``Batch.set_models``), or on the batch's model with some of its fields given
per-simulation values (``Batch.expand``, MuJoCo's domain randomisation). A sweep over a payload
gives every copy a model of its own that differs from the others in seven arrays (the payload's
mass and inertia and the constants MuJoCo derives from them); stepped on 64 models the physics
walks 64 models through the cache at every instant, stepped on one with those seven arrays
expanded it reads one: a 64-copy arm sweep task measured 0.91x the time (pairwise median of 8
alternated runs in one process, rows equal).

:func:`batch_models` chooses, and proves the choice exact: copies whose models are bitwise equal
(the same ``mj_saveModel`` bytes) share one; where the distinct models differ only in fields
``Batch.expand`` accepts, each copy runs on the first model with those fields set to its own
values, which is checked to give each distinct model's bytes but for the statistics
(``stat``: mean mass, inertia and size, extent, centre; the compiler's summaries, read by the
constraint solver's tolerance and by the viewer, not by an unconstrained step), allowed to
differ only where the constraint stage is disabled
(:func:`~flatloops.plants.base.constraint_free`); otherwise each copy keeps its own model.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import mujoco
import mujoco.batch
import numpy as np

from flatloops.plants.base import saved_bytes


def shared_models(models: list[mujoco.MjModel]) -> list[mujoco.MjModel]:
    """``models`` for ``Batch.set_models`` with each model that is bitwise equal to an earlier
    one (:func:`~flatloops.plants.base.saved_bytes`) replaced by that one: equal models step
    alike, and fewer distinct models leave more of the cache to the data and the law (the
    suite's 56 flatness copies of five scenarios, 40 of them on equal models: 5-18 % less per
    copy-step on the arm and the AUV)."""
    first: dict[bytes, mujoco.MjModel] = {}
    return [first.setdefault(saved_bytes(m), m) for m in models]


@dataclass
class BatchModels:
    """What :func:`batch_models` chose for one physics batch (:meth:`load` sets it up)."""

    base: mujoco.MjModel  #: the batch's model
    models: list[mujoco.MjModel] | None = None  #: a model per copy (``set_models``), or None
    #: per field ``Batch.expand`` takes, every copy's value stacked (copies first)
    expanded: dict[str, np.ndarray] = field(default_factory=dict)

    def load(self, batch: mujoco.batch.Batch) -> None:
        """Give ``batch`` (made on :attr:`base`) its copies' models or expanded fields."""
        if self.models is not None:
            batch.set_models(self.models)
        for name, values in self.expanded.items():
            batch.expand(name)[...] = values


def batch_models(models: list[mujoco.MjModel]) -> BatchModels:
    """How a batch steps copies on ``models`` (one per copy, one data layout) bitwise as each
    on its own model (module docstring)."""
    blobs = [saved_bytes(m) for m in models]
    first: dict[bytes, int] = {}
    for i, blob in enumerate(blobs):
        first.setdefault(blob, i)
    distinct = list(first.values())
    base = models[distinct[0]]
    if len(distinct) == 1:
        return BatchModels(base)
    names = _expandable_differences([models[i] for i in distinct], [blobs[i] for i in distinct])
    if names is None:
        return BatchModels(base, [models[first[blob]] for blob in blobs])
    return BatchModels(base, None, {name: np.array([_value(m, name) for m in models]) for name in names})


def _expandable_differences(distinct: list[mujoco.MjModel], blobs: list[bytes]) -> list[str] | None:
    """The expandable fields in which the distinct models differ from the first, or None where
    setting those fields (and the statistics) in a copy of the first does not give every one's
    bytes, or the statistics differ while the constraint stage runs."""
    base = distinct[0]
    scratch = copy.copy(base)
    names: list[str] = []
    candidates: list[str] | None = None
    statistics_differ = False
    first = _statistics(base)
    for model, blob in zip(distinct[1:], blobs[1:], strict=True):
        for name in names:
            _assign(scratch, name, _value(model, name))
        _copy_statistics(model, scratch)
        if saved_bytes(scratch) != blob:
            if candidates is None:  # the expandable fields this layout has
                candidates = [n for n in mujoco.batch.MODEL_FIELDS if _size(base, n)]
            if any(_value(model, n).shape != _value(scratch, n).shape for n in candidates):
                return None  # a field of another size (a model with more names or custom data)
            new = [n for n in candidates
                   if n not in names and _value(model, n).tobytes() != _value(scratch, n).tobytes()]
            for name in new:
                _assign(scratch, name, _value(model, name))
            names += new
            if saved_bytes(scratch) != blob:
                return None  # a difference no expanded field carries (a name, a size)
        statistics_differ |= _statistics(model) != first
    constrained = not base.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    return None if statistics_differ and constrained else names


def _value(model: mujoco.MjModel, name: str) -> np.ndarray:
    """Field ``name`` of ``model`` (an array, or ``opt.<name>`` of its options) as an array."""
    if name.startswith("opt."):
        return np.asarray(getattr(model.opt, name[4:]))
    return getattr(model, name)


def _size(model: mujoco.MjModel, name: str) -> int:
    try:
        return _value(model, name).size
    except AttributeError:  # a field this MuJoCo's MjModel does not give
        return 0


def _assign(model: mujoco.MjModel, name: str, value: np.ndarray) -> None:
    if name.startswith("opt."):
        setattr(model.opt, name[4:], value if value.ndim else value.item())
    else:
        getattr(model, name)[...] = value


def _statistics(model: mujoco.MjModel) -> tuple[float, ...]:
    stat = model.stat
    return (stat.meaninertia, stat.meanmass, stat.meansize, stat.extent, *stat.center.tolist())


def _copy_statistics(source: mujoco.MjModel, target: mujoco.MjModel) -> None:
    values, stat = _statistics(source), target.stat
    stat.meaninertia, stat.meanmass, stat.meansize, stat.extent = values[:4]
    stat.center[:] = values[4:]
