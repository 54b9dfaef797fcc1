"""One Zenoh session to one softrod server: queriers per endpoint, JSON and binary calls, error replies
turned into :class:`~softrod.errors.ServerError`. The session runs in Zenoh *client* mode, so opening
fails at once when nothing listens at the address (which is how the embedded default knows to start one)."""

from __future__ import annotations

import json
import threading

import zenoh

from .errors import ProtocolMismatch, ServerError, ServerUnavailable

#: The protocol this client speaks (docs/protocol.md); the server's ``info`` must report the same.
PROTOCOL_VERSION = 1
KEY_ROOT = "softrod/v1"
DEFAULT_CONNECT = "tcp/127.0.0.1:7447"
DEFAULT_NAME = "default"
#: Seconds a request may take before the client gives up (a make of a large batch can take a while).
DEFAULT_TIMEOUT_S = 60.0
ENDPOINTS = ("tasks", "make", "reset", "step", "close", "info")
#: Seconds :func:`discover_servers` waits for the servers' answers (it returns as soon as all answered).
DISCOVERY_TIMEOUT_S = 5.0


def client_config(address: str) -> zenoh.Config:
    """Zenoh client config: connect to ``address`` only, no listening, no scouting, no shared memory."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([address]))
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    conf.insert_json5("transport/shared_memory/enabled", "false")
    return conf


def open_session(address: str) -> zenoh.Session:
    """Opens a client session to ``address``; raises :class:`ServerUnavailable` if nothing listens there."""
    try:
        return zenoh.open(client_config(address))
    except Exception as e:  # zenoh raises ZError with the transport's message
        raise ServerUnavailable(f"cannot connect to {address}: {e}") from e


def check_protocol(info: dict, conn: "Connection") -> dict:
    """Raises :class:`ProtocolMismatch` naming both versions unless the server's ``info`` speaks ours."""
    return check_protocol_of(info, conn.name, conn.address)


def check_protocol_of(info: dict, name: str, address: str) -> dict:
    """:func:`check_protocol` for the server ``name`` reached through ``address``."""
    theirs = info.get("protocol") if isinstance(info, dict) else None
    if theirs != PROTOCOL_VERSION:
        raise ProtocolMismatch(
            f"softrod server {name!r} at {address} speaks protocol {theirs!r} "
            f"(server version {info.get('version', '?') if isinstance(info, dict) else '?'}), "
            f"this client speaks protocol {PROTOCOL_VERSION}; use matching versions")
    return info


def discover_servers(address: str = DEFAULT_CONNECT, timeout_s: float = DISCOVERY_TIMEOUT_S) -> list[str]:
    """The names of every softrod server reachable through ``address`` (a router that servers connect
    to, or a server), sorted, so ``make_vec(id, n, connect=address, name=discover_servers(address))``
    shards the same way on every run. One wildcard ``info`` query, answered by each server's queryable.
    Raises :class:`ServerUnavailable` if none answers, :class:`ProtocolMismatch` for one that speaks
    another protocol."""
    session = open_session(address)
    try:
        replies = session.get(f"{KEY_ROOT}/*/info", target=zenoh.QueryTarget.ALL,
                              consolidation=zenoh.ConsolidationMode.NONE, timeout=timeout_s)
        infos = []
        for reply in replies:
            if reply.ok is None:
                continue  # an error reply names no server; info never refuses
            try:
                infos.append(json.loads(reply.ok.payload.to_bytes()))
            except ValueError:
                continue
    finally:
        session.close()
    names = set()
    for info in infos:
        name = info.get("server") if isinstance(info, dict) else None
        check_protocol_of(info, str(name), address)
        names.add(str(name))
    if not names:
        raise ServerUnavailable(f"no softrod server answers through {address} (waited {timeout_s} s)")
    return sorted(names)


class PendingReply:
    """A query in flight; :meth:`result` waits for its reply."""

    def __init__(self, conn: "Connection", endpoint: str, handler):
        self._conn, self._endpoint, self._handler = conn, endpoint, handler

    def result(self) -> bytes:
        """The reply's payload; raises ServerError for an error reply, ServerUnavailable for none."""
        try:
            reply = self._handler.recv()
        except Exception as e:
            raise ServerUnavailable(
                f"no reply from softrod server {self._conn.name!r} at {self._conn.address} "
                f"on {self._endpoint} (not running, or timed out after {self._conn.timeout_s} s)"
            ) from e
        if reply.ok is not None:
            return reply.ok.payload.to_bytes()
        raw = reply.err.payload.to_bytes()
        try:
            body = json.loads(raw)
            code, message = body["code"], body["message"]
        except Exception:
            code, message = "internal", raw.decode(errors="replace")
        raise ServerError(code, message, self._endpoint)


class Connection:
    """A session to the server ``name`` reachable at ``address``."""

    def __init__(self, address: str = DEFAULT_CONNECT, name: str = DEFAULT_NAME, timeout_s: float = DEFAULT_TIMEOUT_S):
        self.address, self.name, self.timeout_s = address, name, timeout_s
        self._session = open_session(address)
        self._lock = threading.Lock()
        self._queriers = {
            ep: self._session.declare_querier(f"{KEY_ROOT}/{name}/{ep}", timeout=timeout_s) for ep in ENDPOINTS
        }
        self._closed = False

    def send(self, endpoint: str, payload: bytes | None) -> PendingReply:
        """Sends a request without waiting (so several shards can work at once)."""
        if self._closed:
            raise ServerUnavailable("the connection is closed")
        q = self._queriers[endpoint]
        handler = q.get(payload=payload) if payload is not None else q.get()
        return PendingReply(self, endpoint, handler)

    def call(self, endpoint: str, payload: bytes | None = None) -> bytes:
        """Sends a request and waits for its reply."""
        return self.send(endpoint, payload).result()

    def call_json(self, endpoint: str, obj=None):
        """A JSON request (``obj`` None sends no payload) and its decoded JSON reply."""
        payload = None if obj is None else json.dumps(obj).encode()
        return json.loads(self.call(endpoint, payload))

    def ping(self) -> dict:
        """The server's ``info`` (raises ServerUnavailable if it does not answer)."""
        return self.call_json("info")

    def close(self):
        """Closes the session; closing twice is fine."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            for q in self._queriers.values():
                try:
                    q.undeclare()
                except Exception:
                    pass
            try:
                self._session.close()
            except Exception:
                pass
