"""A single gymnasium ``Env`` backed by a one-env batch on a softrod server."""

from __future__ import annotations

from typing import Any, SupportsFloat

import numpy as np
import gymnasium
from numpy.typing import ArrayLike, NDArray

from ._connection import DEFAULT_NAME, DEFAULT_TIMEOUT_S
from .vector import SoftrodVectorEnv


class SoftrodEnv(gymnasium.Env):
    """A softrod task as one gymnasium environment (``gymnasium.make("softrod/GravComp-v0", connect=...)``).

    ## Description
    The task runs on a softrod-server; this class only moves arrays. The server's spec defines every
    space, so shapes are never written twice (``env.spec_json`` holds it).

    ## Action and Observation Space
    Actions: float32 Box in [-1, 1]^k, which the server maps to the task's residual tension range.
    Observations: float32 Box with the task's finite bounds; ``spec_json["observation_slices"]`` names
    each slice with its unit.

    ## Rewards
    ``info`` carries the task's ``reward_*`` terms (``spec_json["info_slices"]``); reset returns the same keys.

    ## Starting State
    Drawn by the server from the seed: ``reset(seed=s)`` repeats exactly; ``reset()`` continues the stream.

    ## Episode End
    Termination and truncation (time limit ``spec_json["max_episode_steps"]``) come from the server.

    ## Arguments
    ``connect`` (Zenoh endpoint, default tcp/127.0.0.1:7447; a local server is started if none answers),
    ``name`` (server name), ``timeout_s``, and task config overrides as keywords.

    ## Version History
    - v0: first version.
    """

    metadata = {"render_modes": []}

    def __init__(self, task_id: str, connect: str | None = None, name: str = DEFAULT_NAME,
                 timeout_s: float = DEFAULT_TIMEOUT_S, render_mode: str | None = None, embedded: bool = True,
                 **config: Any) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode={render_mode!r}: softrod envs do not render")
        self._venv = SoftrodVectorEnv(task_id, num_envs=1, connect=connect, name=name, autoreset="next_step",
                                      timeout_s=timeout_s, embedded=embedded, **config)
        self.spec_json = self._venv.spec_json
        self.observation_space = self._venv.single_observation_space
        self.action_space = self._venv.single_action_space
        self.render_mode = None

    @staticmethod
    def _single_info(infos: dict[str, Any]) -> dict[str, Any]:
        def one(v):
            x = v[0]
            if isinstance(x, np.ndarray):
                return x.copy()
            return x.item() if isinstance(x, np.generic) else x
        return {k: one(v) for k, v in infos.items() if not k.startswith("_")}

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        obs, infos = self._venv.reset(seed=seed, options=options)
        return obs[0].copy(), self._single_info(infos)

    def step(self, action: ArrayLike) -> tuple[NDArray[np.float32], SupportsFloat, bool, bool, dict[str, Any]]:
        a = np.asarray(action)
        if not np.issubdtype(a.dtype, np.floating):
            raise TypeError(f"action must be floating point (float32), got dtype {a.dtype}")
        if a.shape != self.action_space.shape:
            raise ValueError(f"action has shape {a.shape}, expected {self.action_space.shape}")
        obs, rew, term, trunc, infos = self._venv.step(a[None])
        return obs[0].copy(), float(rew[0]), bool(term[0]), bool(trunc[0]), self._single_info(infos)

    def close(self) -> None:
        self._venv.close()
