"""Binary frames of the hot path (reset and step), as in docs/protocol.md: a 32-byte little-endian
header, then contiguous arrays that numpy reads with ``numpy.frombuffer`` (no compiled extension)."""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass

import numpy as np

MAGIC = b"SRFR"
VERSION = 1
HEADER = struct.Struct("<4sHHQIIII")  # magic, version, kind, handle, num_envs, a, b, c
HEADER_LEN = HEADER.size  # 32

RESET_REQUEST = 1
STEP_REQUEST = 2
RESET_REPLY = 3
STEP_REPLY = 4
FLAG_HAS_FINAL = 1
FLAG_HAS_NOTES = 2

SEED_MODE_NONE = 0
SEED_MODE_BASE = 1
SEED_MODE_PER_ENV = 2


class FrameError(ValueError):
    """A frame failed to decode; the message names the cause."""


def encode_reset(handle: int, num_envs: int, seeds=None, options=None) -> bytes:
    """A reset request. ``seeds``: None, an int (env i gets seed + i), or one int per env."""
    if seeds is None:
        mode, seed_list = SEED_MODE_NONE, []
    elif isinstance(seeds, (int, np.integer)):
        mode, seed_list = SEED_MODE_BASE, [int(seeds)]
    else:
        seed_list = [int(s) for s in seeds]
        if len(seed_list) != num_envs:
            raise ValueError(f"{len(seed_list)} seeds for {num_envs} envs")
        mode = SEED_MODE_PER_ENV
    for s in seed_list:
        if not 0 <= s < 2**64:
            raise ValueError(f"seed {s} must be in [0, 2**64)")
    opts = b"" if options is None else json.dumps(options).encode()
    head = HEADER.pack(MAGIC, VERSION, RESET_REQUEST, handle, num_envs, mode, len(seed_list), len(opts))
    return head + np.asarray(seed_list, dtype="<u8").tobytes() + opts


def encode_step(handle: int, actions: np.ndarray) -> bytes:
    """A step request from a ``(num_envs, action_size)`` float32 array."""
    a = np.ascontiguousarray(actions, dtype="<f4")
    if a.ndim != 2:
        raise ValueError(f"actions must be 2-D (num_envs, action_size), got shape {a.shape}")
    n, k = a.shape
    return HEADER.pack(MAGIC, VERSION, STEP_REQUEST, handle, n, k, 0, 0) + a.tobytes()


@dataclass
class BatchReply:
    """A decoded reset or step reply; arrays are read-only views of the frame's bytes."""

    kind: int
    handle: int
    obs: np.ndarray  # (n, obs_size) float32
    rewards: np.ndarray  # (n,) float64
    terminated: np.ndarray  # (n,) bool
    truncated: np.ndarray  # (n,) bool
    info: np.ndarray  # (n, info_size) float32
    final_obs: np.ndarray | None  # (n, obs_size) float32, same-step only
    final_info: np.ndarray | None  # (n, info_size) float32, same-step only
    has_final: np.ndarray | None  # (n,) bool, same-step only
    notes: list  # [{"env", "code", "message"}], per-env failure reasons (docs/protocol.md, "Notes")


def decode_header(buf: bytes):
    """Checks magic, version and kind; returns ``(kind, handle, num_envs, a, b, c)``."""
    if len(buf) < HEADER_LEN:
        raise FrameError(f"frame too short: {len(buf)} bytes, the header alone is {HEADER_LEN}")
    magic, version, kind, handle, n, a, b, c = HEADER.unpack_from(buf, 0)
    if magic != MAGIC:
        raise FrameError(f"bad magic {magic!r}, expected {MAGIC!r}")
    if version != VERSION:
        raise FrameError(f"unsupported frame version {version}, this client speaks {VERSION}")
    if kind not in (RESET_REQUEST, STEP_REQUEST, RESET_REPLY, STEP_REPLY):
        raise FrameError(f"unknown frame kind {kind}")
    return kind, handle, n, a, b, c


def decode_reply(buf: bytes) -> BatchReply:
    """Decodes a reset or step reply (layout: docs/protocol.md, "Reply frame")."""
    kind, handle, n, o, i, flags = decode_header(buf)
    if kind not in (RESET_REPLY, STEP_REPLY):
        raise FrameError(f"wrong frame kind {kind}, expected a reply (3 or 4)")
    if flags & ~(FLAG_HAS_FINAL | FLAG_HAS_NOTES):
        raise FrameError(f"unknown reply flags {flags:#x}")
    fin = bool(flags & FLAG_HAS_FINAL)
    body = 8 * n + 4 * n * o + 4 * n * i + 2 * n
    if fin:
        body += 4 * n * o + 4 * n * i + n
    end = HEADER_LEN + body
    notes = []
    if flags & FLAG_HAS_NOTES:
        if len(buf) < end + 4:
            raise FrameError(f"frame length {len(buf)} bytes, its notes section starts at {end}")
        (notes_len,) = struct.unpack_from("<I", buf, end)
        if len(buf) != end + 4 + notes_len:
            raise FrameError(f"frame length {len(buf)} bytes, but its header declares {end + 4 + notes_len}")
        try:
            notes = json.loads(bytes(buf[end + 4:]))
        except ValueError as e:
            raise FrameError(f"notes section: {e}") from e
    elif len(buf) != end:
        raise FrameError(f"frame length {len(buf)} bytes, but its header declares {end}")
    off = HEADER_LEN

    def take(dtype, count, shape):
        nonlocal off
        arr = np.frombuffer(buf, dtype=dtype, count=count, offset=off).reshape(shape)
        off += arr.nbytes
        return arr

    rewards = take("<f8", n, (n,))
    obs = take("<f4", n * o, (n, o))
    info = take("<f4", n * i, (n, i))
    final_obs = final_info = has_final = None
    if fin:
        final_obs = take("<f4", n * o, (n, o))
        final_info = take("<f4", n * i, (n, i))
    terminated = take("u1", n, (n,)).astype(bool)
    truncated = take("u1", n, (n,)).astype(bool)
    if fin:
        has_final = take("u1", n, (n,)).astype(bool)
    return BatchReply(kind, handle, obs, rewards, terminated, truncated, info, final_obs, final_info, has_final,
                      notes)


def parse_hex_fixture(text: str) -> bytes:
    """Bytes of a fixture file: hex digits, whitespace ignored, ``#`` comments to end of line."""
    digits = "".join("".join(line.split("#", 1)[0].split()) for line in text.splitlines())
    return bytes.fromhex(digits)
