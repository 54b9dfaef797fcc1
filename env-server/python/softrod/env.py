"""A single gymnasium ``Env`` backed by a one-env batch on a softrod server."""

from __future__ import annotations

from typing import Any, SupportsFloat

import numpy as np
import gymnasium
from numpy.typing import ArrayLike, NDArray

from . import render
from ._connection import DEFAULT_NAME, DEFAULT_TIMEOUT_S
from .errors import ServerError
from .vector import SoftrodVectorEnv

RENDER_MODES = ("rgb_array", "human")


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
    ``name`` (server name), ``timeout_s``, ``render_mode``, and task config overrides as keywords.

    ## Rendering
    ``render_mode="rgb_array"``: :meth:`render` returns an (H, W, 3) uint8 frame of the current state
    (reference, plant and, with ``baseline=True``, baseline backbones and markers; tensions as bars), drawn
    by :mod:`softrod.render` with matplotlib's Agg backend (``pip install 'softrod[render]'``).
    ``"human"`` shows the same frames in a window where a display exists. The env asks the server for the
    task's opt-in render outputs (config ``render_points``), which leave observations and rewards unchanged.

    ## Version History
    - v0: first version.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 100}

    def __init__(self, task_id: str, connect: str | None = None, name: str = DEFAULT_NAME,
                 timeout_s: float = DEFAULT_TIMEOUT_S, render_mode: str | None = None, embedded: bool = True,
                 **config: Any) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode={render_mode!r} must be None or one of {list(RENDER_MODES)}")
        self.render_mode = render_mode
        self._renderer = self._viewer = None
        self._last: tuple[NDArray[np.float32], dict[str, Any]] | None = None
        if render_mode is not None:
            render.require_matplotlib(render_mode)
            if render_mode == "human" and not render.has_display():
                raise ValueError("render_mode='human' needs a display (neither DISPLAY nor WAYLAND_DISPLAY "
                                 "is set); use render_mode='rgb_array'")
            config.setdefault("render_points", render.RENDER_POINTS)
        try:
            self._venv = SoftrodVectorEnv(task_id, num_envs=1, connect=connect, name=name,
                                          autoreset="next_step", timeout_s=timeout_s, embedded=embedded,
                                          **config)
        except ServerError as e:
            if render_mode is not None and e.code in ("invalid_config", "bad_request") \
                    and "render_points" in e.message:
                raise ValueError(f"render_mode={render_mode!r}: {task_id} on this server has no render "
                                 f"outputs (it refused the config field render_points: {e.message})") from e
            raise
        self.spec_json = self._venv.spec_json
        self.observation_space = self._venv.single_observation_space
        self.action_space = self._venv.single_action_space
        fps = 1.0 / float(self.spec_json.get("control_period_s") or 0.01)
        # What this task can draw here (check_env tries each declared mode).
        self.metadata = {**type(self).metadata, "render_modes": render.available_modes(self.spec_json),
                         "render_fps": fps}
        if render_mode is not None:
            self._renderer = render.FrameRenderer(self.spec_json)
            if render_mode == "human":
                self._viewer = render.HumanViewer(fps)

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
        out = obs[0].copy(), self._single_info(infos)
        self._shown(out)
        return out

    def step(self, action: ArrayLike) -> tuple[NDArray[np.float32], SupportsFloat, bool, bool, dict[str, Any]]:
        a = np.asarray(action)
        if not np.issubdtype(a.dtype, np.floating):
            raise TypeError(f"action must be floating point (float32), got dtype {a.dtype}")
        if a.shape != self.action_space.shape:
            raise ValueError(f"action has shape {a.shape}, expected {self.action_space.shape}")
        obs, rew, term, trunc, infos = self._venv.step(a[None])
        o, info = obs[0].copy(), self._single_info(infos)
        self._shown((o, info))
        return o, float(rew[0]), bool(term[0]), bool(trunc[0]), info

    def _shown(self, state: tuple[NDArray[np.float32], dict[str, Any]]) -> None:
        """Keeps the latest state for :meth:`render` (and shows it at once in human mode)."""
        if self.render_mode is None:
            return
        self._last = state
        if self.render_mode == "human":
            self.render()

    def render(self) -> NDArray[np.uint8] | None:
        """The frame of the current state ((H, W, 3) uint8) in ``rgb_array`` mode; shows it in ``human``
        mode (returns None); None without a render mode."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode: make the env with "
                                  "render_mode='rgb_array' (or 'human')")
            return None
        if self._last is None:
            raise gymnasium.error.ResetNeeded("call reset() before render()")
        frame = self._renderer.draw(*self._last)
        if self._viewer is not None:
            self._viewer.show(frame)
            return None
        return frame

    def close(self) -> None:
        if getattr(self, "_viewer", None) is not None:
            self._viewer.close()
        if getattr(self, "_renderer", None) is not None:
            self._renderer.close()
        if hasattr(self, "_venv"):
            self._venv.close()
