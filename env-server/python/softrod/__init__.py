"""softrod: gymnasium and Stable-Baselines3 environments of tendon-driven soft continuum robots, served
by ``softrod-server`` over Zenoh (protocol: docs/protocol.md).

- ``gymnasium.make("softrod/GravComp-v0", connect="tcp/127.0.0.1:7447", **config)`` → :class:`SoftrodEnv`
- :func:`make_vec` → :class:`SoftrodVectorEnv` (``autoreset="next_step" | "same_step"``, sharding)
- :class:`softrod.sb3.VecEnv` → SB3's ``VecEnv``
- :func:`serve` → a local server (context manager); started automatically when nothing answers.
- :func:`serve_router`, :func:`discover_servers` → several servers behind one Zenoh router, one client.
"""

from __future__ import annotations

import gymnasium

from .env import SoftrodEnv
from .errors import ProtocolMismatch, ServerError, ServerUnavailable
from ._connection import discover_servers
from .server import LocalRouter, LocalServer, find_server_binary, serve, serve_router
from .vector import SoftrodVectorEnv, make_vec

__all__ = ["SoftrodEnv", "SoftrodVectorEnv", "make_vec", "serve", "LocalServer", "ServerError",
           "ServerUnavailable", "ProtocolMismatch", "find_server_binary", "TASK_IDS", "REAL_TASK_IDS",
           "serve_router", "LocalRouter", "discover_servers"]

# Task ids registered with gymnasium at import (statically: importing queries nothing), generated from the
# Rust registries; the protocol test task is not among them (tests register it themselves).
from ._task_ids import REAL_TASK_IDS, TASK_IDS

for _id in TASK_IDS + REAL_TASK_IDS:
    if _id not in gymnasium.registry:
        gymnasium.register(id=_id, entry_point="softrod.env:SoftrodEnv", kwargs={"task_id": _id},
                           disable_env_checker=False)
