r"""A trained policy as a portable file, and its inference in NumPy alone.

The ``learned`` controller (:mod:`flatloops.controllers.learned`) runs a policy trained by an RL
library (``python -m bench learn``, PPO from sbx-rl on JAX) without that library: what it needs
is a multilayer perceptron's weights and the observation normalisation of the training, which
this module reads from an ``.npz`` file (NumPy's own format: no pickle, no framework).

The file (one per system, ``assets/policies/<system>.npz``) holds:

- ``W0, b0, W1, b1, ...``: the actor's dense layers (``W``: inputs x outputs), applied as
  :math:`h_{i+1} = \tanh(h_i W_i + b_i)` and, for the last, :math:`\mu = h W + b` (the mean of
  the Gaussian policy, its deterministic action), then clipped to [-1, 1] as the library's
  ``predict`` clips an action to its box;
- ``obs_mean``, ``obs_var``, ``clip_obs``, ``epsilon``: the running normalisation of
  Stable-Baselines3's ``VecNormalize``, :math:`\mathrm{clip}((o - m)/\sqrt{v + \epsilon},
  \pm c)`;
- ``scale`` [N m or N, per input], ``decision_period`` [s], ``angle_axes``, ``memory`` [s]: the
  residual's size, how often it decides, which entries of :math:`x_{13}` are angles, the time
  constant of the error's leaky integral it observes (0: none)
  (:mod:`flatloops.controllers.learned`);
- ``check_obs``, ``check_actions``: observations met during training and the actions the
  training library gave for them, so that the NumPy inference is checked against the library
  without installing it (``tests/test_learned.py``);
- ``meta``: JSON of how it was trained (command, seed, steps, wall time, versions, cases).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flatloops.errors import InvalidParameter

FORMAT = "flatloops-policy/1"  #: the ``format`` entry of a policy file


@dataclass(frozen=True)
class Policy:
    """A deterministic policy: normalise the observation, run the MLP, clip to [-1, 1].

    Attributes:
        weights, biases: the dense layers, ``weights[i]`` of shape (inputs, outputs).
        obs_mean, obs_var: the normalisation's statistics, shape (observations,).
        clip_obs: the normalised observation's bound.
        epsilon: added to the variance.
        scale: the residual input per unit action [N m or N], shape (inputs,).
        decision_period: the time each decision is held [s].
        angle_axes: the entries of :math:`x_{13}` that are angles (their sine and cosine are
            observed).
        memory: the time constant of the leaky integral of :math:`e_{13}` observed [s] (0: none).
        check_obs, check_actions: recorded pairs of the training library (may be empty).
        meta: how it was trained (a dict).
    """

    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]
    obs_mean: np.ndarray
    obs_var: np.ndarray
    clip_obs: float
    epsilon: float
    scale: np.ndarray
    decision_period: float
    angle_axes: tuple[int, ...]
    memory: float = 0.0
    check_obs: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    check_actions: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    meta: dict = field(default_factory=dict)

    def _check(self):
        sizes = [w.shape for w in self.weights]
        if not sizes or any(len(s) != 2 for s in sizes):
            raise InvalidParameter(f"policy layers must be matrices, got shapes {sizes}")
        chained = all(a[1] == b[0] for a, b in zip(sizes, sizes[1:], strict=False))
        fitting = len(self.biases) == len(sizes) and all(
            b.shape == (s[1],) for s, b in zip(sizes, self.biases, strict=True))
        if not (chained and fitting):
            raise InvalidParameter(f"policy layers do not chain: shapes {sizes}, biases "
                                   f"{[b.shape for b in self.biases]}")
        if self.obs_mean.shape != (sizes[0][0],) or self.obs_var.shape != (sizes[0][0],):
            raise InvalidParameter(f"policy normalisation has shape {self.obs_mean.shape}, its first layer "
                                   f"takes {sizes[0][0]} observations")
        if self.scale.shape != (sizes[-1][1],):
            raise InvalidParameter(f"policy scale has shape {self.scale.shape}, its last layer gives "
                                   f"{sizes[-1][1]} actions")

    @property
    def observations(self) -> int:
        return self.weights[0].shape[0]

    @property
    def actions(self) -> int:
        return self.weights[-1].shape[1]

    def __post_init__(self):
        self._check()
        # what every call uses, computed once: the layers in float64 (the float32 weights exactly),
        # so that no call converts them, and the normalisation's standard deviation
        object.__setattr__(self, "_layers", [(w.astype(np.float64), b.astype(np.float64))
                                             for w, b in zip(self.weights, self.biases, strict=True)])
        object.__setattr__(self, "_std", np.sqrt(self.obs_var + self.epsilon))

    def normalise(self, obs: np.ndarray) -> np.ndarray:
        """``VecNormalize``'s observation: :math:`\\mathrm{clip}((o - m)/\\sqrt{v + \\epsilon}, \\pm c)`."""
        return np.clip((obs - self.obs_mean) / self._std, -self.clip_obs, self.clip_obs)

    def act(self, normalised: np.ndarray) -> np.ndarray:
        """The deterministic action in [-1, 1] for a normalised observation (or rows of them)."""
        h = normalised
        *hidden, (w, b) = self._layers
        for wi, bi in hidden:
            h = np.tanh(h @ wi + bi)
        return np.clip(h @ w + b, -1.0, 1.0)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """The action for a raw observation (float32, as the training environment gives it)."""
        return self.act(self.normalise(np.asarray(obs, dtype=np.float32)))

    def save(self, path: str | Path) -> Path:
        """Write the policy file (atomically: a temporary file renamed into place)."""
        from flatloops.util.io import temporary_path

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {f"W{i}": w for i, w in enumerate(self.weights)}
        arrays |= {f"b{i}": b for i, b in enumerate(self.biases)}
        arrays |= dict(obs_mean=self.obs_mean, obs_var=self.obs_var, clip_obs=np.float64(self.clip_obs),
                       epsilon=np.float64(self.epsilon), scale=self.scale,
                       decision_period=np.float64(self.decision_period),
                       angle_axes=np.asarray(self.angle_axes, dtype=np.int64),
                       memory=np.float64(self.memory),
                       check_obs=self.check_obs, check_actions=self.check_actions,
                       meta=np.asarray(json.dumps(self.meta, sort_keys=True)), format=np.asarray(FORMAT))
        temporary = temporary_path(path)
        with open(temporary, "wb") as handle:
            np.savez_compressed(handle, **arrays)
        temporary.replace(path)
        return path


def load_policy(path: str | Path) -> Policy:
    """The :class:`Policy` of a file written by :meth:`Policy.save`; a missing or malformed file
    is an :class:`~flatloops.errors.InvalidParameter` naming it."""
    path = Path(path)
    if not path.is_file():
        raise InvalidParameter(f"no policy file {str(path)!r}")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except Exception as exc:
        raise InvalidParameter(f"policy file {str(path)!r} is not readable: "
                               f"{type(exc).__name__}: {exc}") from None
    if str(arrays.get("format", "")) != FORMAT:
        raise InvalidParameter(f"policy file {str(path)!r} is not a {FORMAT} file")
    layers = sum(1 for name in arrays if name.startswith("W"))
    try:
        return Policy(
            weights=tuple(arrays[f"W{i}"] for i in range(layers)),
            biases=tuple(arrays[f"b{i}"] for i in range(layers)),
            obs_mean=arrays["obs_mean"], obs_var=arrays["obs_var"],
            clip_obs=float(arrays["clip_obs"]), epsilon=float(arrays["epsilon"]),
            scale=arrays["scale"], decision_period=float(arrays["decision_period"]),
            angle_axes=tuple(int(i) for i in arrays["angle_axes"]),
            memory=float(arrays.get("memory", 0.0)),
            check_obs=arrays["check_obs"], check_actions=arrays["check_actions"],
            meta=json.loads(str(arrays["meta"])))
    except KeyError as exc:
        raise InvalidParameter(f"policy file {str(path)!r} has no entry {exc.args[0]!r}") from None
