"""Exceptions of the softrod client."""

from __future__ import annotations


class ServerError(RuntimeError):
    """The server refused a request. ``code`` is the machine-readable error code of docs/protocol.md
    (``invalid_request``, ``unknown_handle``, ``unknown_task``, ``invalid_config``, ``limit_exceeded``,
    ``bad_frame``, ``bad_request``, ``closed``, ``backend``, ``busy``, ``internal``); ``message`` is the
    server's text."""

    def __init__(self, code: str, message: str, endpoint: str = "") -> None:
        self.code = code
        self.message = message
        self.endpoint = endpoint
        where = f" ({endpoint})" if endpoint else ""
        super().__init__(f"[{code}]{where} {message}")


class ServerUnavailable(ConnectionError):
    """No softrod server answers at the given address and name."""


class ProtocolMismatch(RuntimeError):
    """The server speaks another protocol version than this client; the message names both."""
