r"""``python -m bench learn``: train the ``learned`` controller's residual policy with PPO.

PPO from sbx-rl (Stable-Baselines3's algorithms on JAX; the ``learn`` extra) on
:class:`~flatloops.envs.residual.ResidualEnv` copies in Stable-Baselines3's ``DummyVecEnv``
(each copy its own turn of the training cases), observations and rewards through
``VecNormalize``; then the actor's layers and the normalisation are written to a policy file
(:mod:`flatloops.controllers.policy`) with observations met on a held-out case and the library's
actions for them, and the held-out case is run by flatness and by the trained controller and both
printed. The training is deterministic given ``--seed`` on one machine (JAX on CPU, the
environments' seeds); wall time is printed and kept in the file's ``meta``.

The settings per system (:data:`TRAINING`): the residual's scale, its decision period, the
angle axes, the cases (trajectories 1, 2, 4-8 under nominal, mismatch, disturbance, bias and
noise; trajectory 3 is held out) and PPO's batch.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import sys
import time
from dataclasses import dataclass

import numpy as np

from flatloops.errors import InvalidParameter

#: what ``pip install`` needs for ``learn``
EXTRA = 'pip install "flatloops[learn]"'
HELD_OUT = (3, "mismatch")  #: the case the file's check pairs come from, never trained on


@dataclass(frozen=True)
class Training:
    """How the residual of one system is trained.

    Attributes:
        scale: the residual per unit action [N m or N], per input.
        decision_period: how long each action is held [s].
        angle_axes: entries of :math:`x_{13}` observed as sine and cosine.
        memory: the time constant of the error's leaky integral observed [s] (0: none).
        trajectories, scenarios: the training cases (every pair).
        copies: environment copies stepped per PPO step.
        n_steps, batch_size: PPO's rollout length per copy and minibatch.
        steps: the default number of decisions.
    """

    scale: tuple[float, ...]
    decision_period: float
    angle_axes: tuple[int, ...]
    memory: float = 0.0
    trajectories: tuple[int, ...] = (1, 2, 4, 5, 6, 7, 8)
    scenarios: tuple[str, ...] = ("nominal", "mismatch", "disturbance", "bias", "noise")
    copies: int = 8
    n_steps: int = 256
    batch_size: int = 256
    steps: int = 600_000

    def cases(self) -> list[tuple[int, str]]:
        return [(t, s) for s in self.scenarios for t in self.trajectories]


TRAINING = {
    "arm": Training(scale=(2.0, 1.0, 0.3), decision_period=0.01, angle_axes=(0, 1, 2)),
    "auv": Training(scale=(10.0, 3.0, 0.1), decision_period=0.05, angle_axes=(2,), steps=150_000),
}


def _libraries():
    try:
        from sbx import PPO
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
    except ImportError as exc:
        raise InvalidParameter(f"python -m bench learn needs sbx-rl ({exc.name} is not installed): "
                               f"{EXTRA}") from None
    return PPO, DummyVecEnv, VecNormalize


def _copy_cases(cases: list, copy: int, copies: int, seed: int) -> list:
    """Copy ``copy``'s turn of the cases: all of them, shuffled by the seed, rotated per copy."""
    order = np.random.default_rng(seed).permutation(len(cases))
    shift = copy * len(cases) // copies
    return [cases[i] for i in np.roll(order, -shift)]


def export(model, normaliser, training: Training, check_obs: np.ndarray, meta: dict):
    """The :class:`~flatloops.controllers.policy.Policy` of a trained sbx PPO ``model``."""
    from flatloops.controllers.policy import Policy

    params = model.policy.actor_state.params["params"]
    dense = sorted((k for k in params if k.startswith("Dense_")), key=lambda k: int(k.split("_")[1]))
    obs_rms = normaliser.obs_rms
    normalised = normaliser.normalize_obs(check_obs)
    actions, _ = model.predict(normalised, deterministic=True)
    return Policy(
        weights=tuple(np.asarray(params[k]["kernel"]) for k in dense),
        biases=tuple(np.asarray(params[k]["bias"]) for k in dense),
        obs_mean=np.asarray(obs_rms.mean, float), obs_var=np.asarray(obs_rms.var, float),
        clip_obs=float(normaliser.clip_obs), epsilon=float(normaliser.epsilon),
        scale=np.asarray(training.scale, float), decision_period=training.decision_period,
        angle_axes=training.angle_axes, memory=training.memory, check_obs=np.asarray(check_obs, np.float32),
        check_actions=np.asarray(actions, np.float32), meta=meta)


def held_out_observations(system: str, training: Training, act, every: int = 5) -> np.ndarray:
    """Observations of the held-out case as the trained policy ``act`` drives it (every
    ``every``-th decision)."""
    from flatloops.envs.residual import ResidualEnv

    with ResidualEnv(system, [HELD_OUT], training.scale, training.decision_period, training.angle_axes,
                     memory=training.memory) as env:
        obs, _ = env.reset()
        seen, done = [], False
        while not done:
            seen.append(obs)
            obs, _, terminated, truncated, _ = env.step(act(obs))
            done = terminated or truncated
    return np.asarray(seen[::every], np.float32)


def run_learn(args: argparse.Namespace) -> int:
    PPO, DummyVecEnv, VecNormalize = _libraries()
    from flatloops.controllers.learned import LearnedResidual
    from flatloops.controllers.policy import load_policy
    from flatloops.envs.residual import ResidualEnv
    from flatloops.runner import evaluate

    system, seed = args.system, args.seed
    if system not in TRAINING:
        raise InvalidParameter(f"--system {system!r}: learn trains {', '.join(TRAINING)}")
    training = TRAINING[system]
    steps = args.steps or training.steps
    cases = training.cases()

    def make(copy):
        return lambda: ResidualEnv(system, _copy_cases(cases, copy, training.copies, seed), training.scale,
                                   training.decision_period, training.angle_axes, seed=seed + copy,
                                   memory=training.memory)

    envs = VecNormalize(DummyVecEnv([make(c) for c in range(training.copies)]), norm_reward=True)
    envs.seed(seed)
    model = PPO("MlpPolicy", envs, seed=seed, verbose=0, n_steps=training.n_steps,
                batch_size=training.batch_size)
    print(f"learn {system}: PPO (sbx-rl) for {steps:,} decisions on {len(cases)} cases "
          f"({training.copies} copies), seed {seed}", flush=True)
    started = time.time()
    model.learn(steps, callback=_Progress(steps))
    wall = time.time() - started
    print(f"trained in {wall:.0f} s ({steps / wall:,.0f} decisions/s)", flush=True)

    envs.training = False
    def act(obs):
        return model.predict(envs.normalize_obs(obs[None]), deterministic=True)[0][0]

    check_obs = held_out_observations(system, training, act)
    meta = {"command": "python -m bench " + " ".join(sys.argv[1:]) if sys.argv[1:2] == ["learn"] else
            f"python -m bench learn --system {system} --steps {steps} --seed {seed}",
            "algorithm": "PPO (sbx-rl), MlpPolicy", "seed": seed, "decisions": steps,
            "wall_time_s": round(wall, 1), "cases": [list(c) for c in cases], "held_out": list(HELD_OUT),
            "copies": training.copies, "n_steps": training.n_steps, "batch_size": training.batch_size,
            "versions": {name: _version(name) for name in ("sbx-rl", "stable_baselines3", "jax", "gymnasium",
                                                            "mujoco", "numpy")}}
    path = export(model, envs, training, check_obs, meta).save(args.out)
    print(f"wrote {path}")

    policy = load_policy(path)
    trajectory, scenario = HELD_OUT
    for label, controller in (("flatness", "flatness"),
                              ("learned", lambda setup: LearnedResidual(setup, policy=policy))):
        row, = evaluate(controller, system, [trajectory], scenario)
        error = row["metrics"]["rms_e13"]
        print(f"held out, trajectory {trajectory} {scenario}: {label:8s} rms e13 {error:.4g}")
    return 0


def _version(name: str) -> str | None:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


class _Progress:
    """Progress: a line rewritten on a terminal, else a line per tenth (for a log)."""

    def __new__(cls, total: int):
        from stable_baselines3.common.callbacks import BaseCallback

        tty = sys.stderr.isatty()
        every = max(1, total // 100 if tty else total // 10)

        class Progress(BaseCallback):
            started = time.time()

            def _on_step(self) -> bool:
                if self.num_timesteps % every < self.training_env.num_envs:
                    line = (f"{self.num_timesteps:,} / {total:,} decisions, "
                            f"{time.time() - self.started:.0f} s")
                    print(f"\r{line}" if tty else line, end="" if tty else "\n", file=sys.stderr, flush=True)
                return True

            def _on_training_end(self) -> None:
                if tty:
                    print(file=sys.stderr)

        return Progress()


def training_table() -> str:
    """Markdown: how each committed policy was trained (from its file's ``meta``)."""
    from flatloops.controllers.learned import SYSTEMS, policy_path
    from flatloops.controllers.policy import load_policy

    lines = ["| system | algorithm | decisions | seed | wall time | cases | network | sbx-rl | jax |",
             "|---|---|---|---|---|---|---|---|---|"]
    for system in SYSTEMS:
        policy = load_policy(policy_path(system))
        meta = policy.meta
        layers = " x ".join(str(w.shape[1]) for w in policy.weights[:-1])
        network = f"{policy.observations} -> {layers} (tanh) -> {policy.actions}"
        versions = meta["versions"]
        lines.append(f"| {system} | {meta['algorithm']} | {meta['decisions']:,} | {meta['seed']} | "
                     f"{meta['wall_time_s']:.0f} s | {len(meta['cases'])} | {network} | "
                     f"{versions['sbx-rl']} | {versions['jax']} |")
    return "\n".join(lines)
