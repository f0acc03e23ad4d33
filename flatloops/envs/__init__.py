"""Gymnasium environments of the benchmark: ``flatloops/<System>-v0`` for every system.

They are registered with Gymnasium when ``flatloops`` is imported (if Gymnasium is
installed: ``pip install "flatloops[gym]"``), or by :func:`register_envs`. See
:mod:`flatloops.envs.tracking` for the spaces, the reward and the episode.
"""

from __future__ import annotations


def env_id(system) -> str:
    """The Gymnasium id of a :class:`~flatloops.systems.System`: ``flatloops/Arm-v0``."""
    return f"flatloops/{system.env_name}-v0"


def register_envs() -> list[str]:
    """Register ``flatloops/<System>-v0`` for every system (again is a no-op); return the ids."""
    import gymnasium

    from flatloops.systems import SYSTEMS

    ids = []
    for name, system in SYSTEMS.items():
        if not system.env_name:
            continue
        ids.append(env_id(system))
        if ids[-1] not in gymnasium.registry:
            gymnasium.register(id=ids[-1], entry_point="flatloops.envs.tracking:TrackingEnv",
                               vector_entry_point="flatloops.envs.vector:TrackingVectorEnv",
                               kwargs={"system": name})
    return ids


__all__ = ["env_id", "register_envs"]
