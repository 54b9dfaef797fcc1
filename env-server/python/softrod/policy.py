"""The saved residual-policy format shared by the trainers (``examples/train_es.py``, ``train_sb3.py``),
:mod:`softrod.evaluate` and ``examples/deploy.py``.

A policy maps a batch of observations to normalized residual actions in [-1, 1]:

    x = clip((obs - obs_mean) / obs_std, -OBS_CLIP, OBS_CLIP)
    h = tanh(W_k h + b_k) for each hidden layer,  a = clip(W_out h + b_out, -1, 1)

with the observation statistics frozen at save time. With no hidden layer it is linear; with all weights
zero it is the zero residual (the feedforward alone).

A file is a numpy ``.npz`` (no pickle): the arrays ``obs_mean``, ``obs_std``, ``w0``, ``b0``, ``w1``, ... and
``meta``, a JSON string with ``format``, ``task_id``, ``obs_dim``, ``act_dim``, ``hidden``, the observation
slice names it was trained on and the task config overrides it was trained with.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: Format tag written in every policy file; a file with another tag is refused.
FORMAT = "softrod-policy-v1"
#: Normalized observations are clipped to ±OBS_CLIP (standard deviations), as SB3's VecNormalize does.
OBS_CLIP = 5.0
#: Smallest standard deviation used to normalize (in the entry's own unit: rad, 1/s, N, m, –): an entry
#: that barely varies in training (e.g. the reference's elongation, ~1e-5) is centred but not blown up
#: into ±OBS_CLIP sign noise, which on this task (sensitive to mN of residual) ruins any policy reading it.
MIN_STD = 1e-2


class PolicyError(ValueError):
    """A policy file or policy that cannot be used: wrong format, wrong shape for the task, bad values."""


@dataclass
class Policy:
    """A residual policy: observation normalization plus a small tanh MLP (linear without hidden layers)."""

    task_id: str
    obs_mean: np.ndarray
    obs_std: np.ndarray
    weights: list[np.ndarray]
    biases: list[np.ndarray]
    observation_names: list[str] = field(default_factory=list)
    config: dict = field(default_factory=dict)

    def __post_init__(self):
        self.obs_mean = np.asarray(self.obs_mean, dtype=np.float64)
        self.obs_std = np.asarray(self.obs_std, dtype=np.float64)
        self.weights = [np.asarray(w, dtype=np.float64) for w in self.weights]
        self.biases = [np.asarray(b, dtype=np.float64) for b in self.biases]
        self._validate()

    # -- construction --------------------------------------------------------------------------

    @classmethod
    def zeros(cls, task_id: str, obs_mean, obs_std, act_dim: int, hidden: tuple[int, ...] = (),
              observation_names=(), config=None, rng: np.random.Generator | None = None) -> "Policy":
        """A policy whose output is exactly zero (the feedforward alone). Hidden layers get small random
        weights from ``rng`` (needed to break symmetry); the output layer is zero."""
        obs_dim = int(np.asarray(obs_mean).size)
        obs_std = np.maximum(np.asarray(obs_std, dtype=np.float64), MIN_STD)
        sizes = [obs_dim, *hidden, int(act_dim)]
        rng = rng or np.random.default_rng(0)
        weights, biases = [], []
        for k, (i, o) in enumerate(zip(sizes[:-1], sizes[1:])):
            last = k == len(sizes) - 2
            weights.append(np.zeros((o, i)) if last else rng.standard_normal((o, i)) / np.sqrt(i))
            biases.append(np.zeros(o))
        return cls(task_id, obs_mean, obs_std, weights, biases, list(observation_names), dict(config or {}))

    # -- shapes and parameters -----------------------------------------------------------------

    @property
    def obs_dim(self) -> int:
        """Length of the observation the policy reads."""
        return int(self.obs_mean.size)

    @property
    def act_dim(self) -> int:
        """Number of actions (plant tendons) it writes."""
        return int(self.biases[-1].size)

    @property
    def hidden(self) -> tuple[int, ...]:
        """Hidden layer sizes (empty: linear)."""
        return tuple(int(b.size) for b in self.biases[:-1])

    def num_params(self) -> int:
        """Number of trainable parameters (weights and biases)."""
        return int(sum(w.size + b.size for w, b in zip(self.weights, self.biases)))

    def flat(self) -> np.ndarray:
        """All weights and biases as one vector (layer by layer, W then b)."""
        return np.concatenate([np.concatenate([w.ravel(), b]) for w, b in zip(self.weights, self.biases)])

    def with_flat(self, theta: np.ndarray) -> "Policy":
        """A copy with the parameters of ``theta`` (the layout of :meth:`flat`)."""
        theta = np.asarray(theta, dtype=np.float64)
        if theta.shape != (self.num_params(),):
            raise PolicyError(f"parameter vector has shape {theta.shape}, expected ({self.num_params()},)")
        weights, biases, k = [], [], 0
        for w, b in zip(self.weights, self.biases):
            weights.append(theta[k:k + w.size].reshape(w.shape))
            k += w.size
            biases.append(theta[k:k + b.size].copy())
            k += b.size
        return Policy(self.task_id, self.obs_mean, self.obs_std, weights, biases, self.observation_names,
                      self.config)

    # -- evaluation ----------------------------------------------------------------------------

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """Observations (batch, obs_dim) → normalized and clipped features."""
        obs = np.asarray(obs, dtype=np.float64)
        if obs.ndim != 2 or obs.shape[1] != self.obs_dim:
            raise PolicyError(f"observations have shape {obs.shape}, the policy reads (batch, {self.obs_dim})")
        return np.clip((obs - self.obs_mean) / self.obs_std, -OBS_CLIP, OBS_CLIP)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions (batch, act_dim) in [-1, 1] as float32 for observations (batch, obs_dim)."""
        h = self.normalize(obs)
        last = len(self.weights) - 1
        for k, (w, b) in enumerate(zip(self.weights, self.biases)):
            h = h @ w.T + b
            if k < last:
                h = np.tanh(h)
        return np.clip(h, -1.0, 1.0).astype(np.float32)

    # -- checks ------------------------------------------------------------------------------

    def _validate(self):
        if self.obs_mean.ndim != 1 or self.obs_std.shape != self.obs_mean.shape:
            raise PolicyError(f"obs_mean {self.obs_mean.shape} and obs_std {self.obs_std.shape} must be equal 1-D")
        if not np.all(self.obs_std > 0):
            raise PolicyError("obs_std must be > 0 everywhere (Policy.zeros floors it at MIN_STD)")
        if not self.weights or len(self.weights) != len(self.biases):
            raise PolicyError(f"{len(self.weights)} weight matrices for {len(self.biases)} bias vectors")
        prev = self.obs_dim
        for k, (w, b) in enumerate(zip(self.weights, self.biases)):
            if w.ndim != 2 or w.shape[1] != prev or b.shape != (w.shape[0],):
                raise PolicyError(f"layer {k}: weight {w.shape} and bias {b.shape} do not follow an input of {prev}")
            prev = w.shape[0]
        for name, arr in [("obs_mean", self.obs_mean), ("obs_std", self.obs_std), *[
                (f"w{k}", w) for k, w in enumerate(self.weights)], *[(f"b{k}", b) for k, b in enumerate(self.biases)]]:
            if not np.all(np.isfinite(arr)):
                raise PolicyError(f"policy array {name} has non-finite entries")

    def check_task(self, task_id: str, obs_dim: int, act_dim: int):
        """Raises :class:`PolicyError` unless the policy fits a task with these shapes. A different task id
        with equal shapes is accepted (e.g. a GravComp policy deployed on the real arm's task)."""
        if obs_dim != self.obs_dim or act_dim != self.act_dim:
            raise PolicyError(
                f"the policy (trained on {self.task_id}) reads {self.obs_dim} observations and writes "
                f"{self.act_dim} actions, but {task_id} has {obs_dim} observations and {act_dim} actions "
                f"(was it trained with other config overrides? it used {json.dumps(self.config)})")

    def check_env(self, env) -> None:
        """:meth:`check_task` against a :class:`softrod.SoftrodVectorEnv` (or anything with its spaces)."""
        self.check_task(getattr(env, "task_id", "?"), int(np.prod(env.single_observation_space.shape)),
                        int(np.prod(env.single_action_space.shape)))

    # -- files -------------------------------------------------------------------------------

    def save(self, path) -> Path:
        """Writes the policy to ``path`` (``.npz`` appended by numpy if missing); returns the path written."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = {"format": FORMAT, "task_id": self.task_id, "obs_dim": self.obs_dim, "act_dim": self.act_dim,
                "hidden": list(self.hidden), "observation_names": self.observation_names, "config": self.config}
        arrays = {"obs_mean": self.obs_mean, "obs_std": self.obs_std, "meta": np.array(json.dumps(meta))}
        for k, (w, b) in enumerate(zip(self.weights, self.biases)):
            arrays[f"w{k}"], arrays[f"b{k}"] = w, b
        # Written beside the target and renamed over it: an interrupted save never leaves half a file.
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as f:
                np.savez(f, **arrays)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except BaseException:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
            raise
        return path

    @classmethod
    def load(cls, path) -> "Policy":
        """Reads a policy file; raises :class:`PolicyError` naming what is wrong with it."""
        path = Path(path)
        if not path.is_file():
            raise PolicyError(f"policy file {path} does not exist")
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as e:
            raise PolicyError(f"{path} is not a softrod policy file (.npz, truncated or corrupt?): "
                              f"{type(e).__name__}: {e}") from e
        if "meta" not in arrays:
            raise PolicyError(f"{path} has no `meta` entry: not a softrod policy file")
        try:
            meta = json.loads(str(arrays["meta"]))
        except json.JSONDecodeError as e:
            raise PolicyError(f"{path}: `meta` is not JSON: {e}") from e
        if meta.get("format") != FORMAT:
            raise PolicyError(f"{path} has format {meta.get('format')!r}, expected {FORMAT!r}")
        layers = len(meta.get("hidden", [])) + 1
        missing = [k for k in ["obs_mean", "obs_std", *[f"{p}{i}" for i in range(layers) for p in "wb"]]
                   if k not in arrays]
        if missing:
            raise PolicyError(f"{path} lacks the arrays {missing}")
        policy = cls(meta.get("task_id", "?"), arrays["obs_mean"], arrays["obs_std"],
                     [arrays[f"w{i}"] for i in range(layers)], [arrays[f"b{i}"] for i in range(layers)],
                     list(meta.get("observation_names", [])), dict(meta.get("config", {})))
        if policy.obs_dim != meta.get("obs_dim") or policy.act_dim != meta.get("act_dim"):
            raise PolicyError(f"{path}: arrays give {policy.obs_dim}→{policy.act_dim}, meta says "
                              f"{meta.get('obs_dim')}→{meta.get('act_dim')}")
        return policy


def observation_names(spec: dict) -> list[str]:
    """One name per observation entry from a task spec's slices, e.g. ``q_plant[0]``."""
    names = []
    for s in spec.get("observation_slices", []):
        names += [s["name"] if s["len"] == 1 else f"{s['name']}[{i}]" for i in range(s["len"])]
    return names
