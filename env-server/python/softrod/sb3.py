"""Stable-Baselines3's ``VecEnv`` API over a same-step softrod batch. Importable without SB3: the class
subclasses SB3's ``VecEnv`` when SB3 is installed, else a small base with the same contract."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .vector import SoftrodVectorEnv

try:  # pragma: no cover - which branch runs depends on the environment
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv as _Base

    HAVE_SB3 = True
except ImportError:
    HAVE_SB3 = False

    class _Base:  # the parts of SB3's VecEnv (2.x) that users and algorithms call
        def __init__(self, num_envs, observation_space, action_space):
            self.num_envs = num_envs
            self.observation_space = observation_space
            self.action_space = action_space
            self.reset_infos = [{} for _ in range(num_envs)]
            self._seeds = [None] * num_envs
            self._options = [{} for _ in range(num_envs)]
            self.render_mode = None

        def step(self, actions):
            self.step_async(actions)
            return self.step_wait()

        def seed(self, seed=None):
            if seed is None:
                seed = int(np.random.randint(0, np.iinfo(np.uint32).max, dtype=np.uint32))
            self._seeds = [seed + idx for idx in range(self.num_envs)]
            return self._seeds

        def set_options(self, options=None):
            if options is None:
                options = {}
            self._options = options if isinstance(options, list) else [dict(options)] * self.num_envs

        def _reset_seeds(self):
            self._seeds = [None] * self.num_envs

        def _reset_options(self):
            self._options = [{} for _ in range(self.num_envs)]

        @property
        def unwrapped(self):
            return self


class VecEnv(_Base):
    """``num_envs`` softrod envs as an SB3 ``VecEnv`` (same-step autoreset, ``terminal_observation``,
    ``TimeLimit.truncated``). Arguments as :class:`~softrod.vector.SoftrodVectorEnv`."""

    def __init__(self, task_id: str, num_envs: int = 1, **kwargs: Any) -> None:
        kwargs.pop("autoreset", None)
        self.venv = SoftrodVectorEnv(task_id, num_envs=num_envs, autoreset="same_step", **kwargs)
        super().__init__(num_envs, self.venv.single_observation_space, self.venv.single_action_space)
        self._actions = None

    def _per_env_infos(self, infos: dict) -> list[dict]:
        keys = [k for k in infos if not k.startswith("_") and k not in ("final_obs", "final_info")]
        return [{k: (infos[k][i].item() if np.ndim(infos[k][i]) == 0 else infos[k][i].copy()) for k in keys}
                for i in range(self.num_envs)]

    def reset(self) -> np.ndarray:
        seeds = self._seeds
        seed_arg = None if all(s is None for s in seeds) else [0 if s is None else int(s) for s in seeds]
        opts = self._options
        opt_arg = None if all(not o for o in opts) else list(opts)
        obs, infos = self.venv.reset(seed=seed_arg, options=opt_arg)
        self.reset_infos = self._per_env_infos(infos)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        actions = np.asarray(self._actions, dtype=np.float32).reshape(self.venv.action_space.shape)
        obs, rewards, term, trunc, infos = self.venv.step(actions)
        dones = term | trunc
        out = self._per_env_infos(infos)
        final = infos.get("final_obs")
        for i in np.flatnonzero(dones):
            out[i]["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
            if final is not None and final[i] is not None:
                out[i]["terminal_observation"] = final[i]
        return obs, rewards.astype(np.float32), dones, out

    def close(self) -> None:
        self.venv.close()

    def _indices(self, indices: int | Sequence[int] | None) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices: int | Sequence[int] | None = None) -> list[Any]:
        """The attribute of the (shared) remote env description, once per index."""
        value = getattr(self.venv, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: int | Sequence[int] | None = None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: int | Sequence[int] | None = None,
                   **method_kwargs: Any) -> list[Any]:
        method = getattr(self.venv, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: int | Sequence[int] | None = None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> list[None]:
        return [None for _ in range(self.num_envs)]
