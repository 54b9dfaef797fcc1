"""Starting a local ``softrod-server``: explicitly with :func:`serve`, or as the embedded default when
nothing answers at the address a client was given (then the client warns and stops it at exit)."""

from __future__ import annotations

import atexit
import logging
import os
import shutil
import signal
import socket
import subprocess
import time
from pathlib import Path

from ._connection import DEFAULT_NAME, Connection, check_protocol
from .errors import ServerUnavailable

log = logging.getLogger("softrod")

BINARY = "softrod-server"
#: How long a started server may take to answer its first ``info`` query.
STARTUP_TIMEOUT_S = 20.0
#: How long a stopping server gets after SIGTERM before SIGKILL.
STOP_TIMEOUT_S = 5.0


def find_server_binary() -> str:
    """``$SOFTROD_SERVER``, else ``softrod-server`` on PATH, else ``$SOFTROD_TARGET_DIR/softrod-server``,
    else the workspace's ``target/release/softrod-server``. Raises FileNotFoundError naming where it looked."""
    tried = []
    env = os.environ.get("SOFTROD_SERVER")
    if env:
        if os.access(env, os.X_OK):
            return env
        tried.append(f"$SOFTROD_SERVER={env}")
    on_path = shutil.which(BINARY)
    if on_path:
        return on_path
    tried.append("PATH")
    candidates = []
    target = os.environ.get("SOFTROD_TARGET_DIR")
    if target:
        candidates.append(Path(target) / BINARY)
    for parent in Path(__file__).resolve().parents:
        if (parent / "Cargo.toml").is_file() and (parent / "env-server").is_dir():
            candidates.append(parent / "target" / "release" / BINARY)
            break
    for c in candidates:
        if os.access(c, os.X_OK):
            return str(c)
        tried.append(str(c))
    raise FileNotFoundError(f"{BINARY} not found (looked in: {', '.join(tried)}); build it with "
                            f"`cargo build --release -p softrod-server` or set SOFTROD_SERVER")


def free_loopback_endpoint() -> str:
    """A ``tcp/127.0.0.1:<port>`` endpoint with a port that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


class LocalServer:
    """A ``softrod-server`` child process; a context manager that stops it on exit."""

    def __init__(self, listen: str | None = None, name: str = DEFAULT_NAME, test_task: bool = False,
                 threads: int | None = None, idle_timeout_s: float | None = None,
                 max_envs_per_batch: int | None = None, max_batches: int | None = None,
                 extra_args: list[str] | None = None, binary: str | None = None, log_file=None):
        self.listen = listen or free_loopback_endpoint()
        self.name = name
        # The server exits when its stdin pipe closes, i.e. when this process ends in any way (SIGKILL too).
        args = [binary or find_server_binary(), "--listen", self.listen, "--name", name, "--exit-on-stdin-close"]
        if test_task:
            args.append("--test-task")
        for flag, v in (("--threads", threads), ("--idle-timeout-s", idle_timeout_s),
                        ("--max-envs-per-batch", max_envs_per_batch), ("--max-batches", max_batches)):
            if v is not None:
                args += [flag, str(v)]
        args += extra_args or []
        self.args = args
        self.proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                     stderr=log_file if log_file is not None else subprocess.DEVNULL)
        try:
            self._wait_ready()
        except BaseException:
            self.stop()
            raise

    def _wait_ready(self):
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        last = None
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"{self.args[0]} exited with code {self.proc.returncode} at startup "
                                   f"(args: {' '.join(self.args[1:])})")
            try:
                conn = Connection(self.listen, self.name, timeout_s=2.0)
                try:
                    check_protocol(conn.ping(), conn)
                    return
                finally:
                    conn.close()
            except ServerUnavailable as e:
                last = e
                time.sleep(0.05)
        raise TimeoutError(f"softrod-server at {self.listen} did not answer within {STARTUP_TIMEOUT_S} s: {last}")

    @property
    def connect(self) -> str:
        """The endpoint clients connect to."""
        return self.listen

    def stop(self):
        """SIGTERM, then SIGKILL after STOP_TIMEOUT_S; stopping twice is fine."""
        if self.proc.stdin is not None and not self.proc.stdin.closed:
            try:
                self.proc.stdin.close()
            except OSError:
                pass
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


def serve(**kwargs) -> LocalServer:
    """Starts a local softrod-server (keyword arguments of :class:`LocalServer`) and waits until it
    answers. Use as a context manager: ``with softrod.serve(test_task=True) as srv: ... srv.connect``."""
    return LocalServer(**kwargs)


_embedded: dict[tuple[str, str], LocalServer] = {}


def _stop_embedded():
    for srv in _embedded.values():
        srv.stop()
    _embedded.clear()


atexit.register(_stop_embedded)


def is_loopback_tcp(address: str) -> bool:
    """True for ``tcp/127.x.x.x:<port>`` and ``tcp/localhost:<port>`` endpoints."""
    if not address.startswith("tcp/"):
        return False
    host = address[4:].rsplit(":", 1)[0]
    return host.startswith("127.") or host == "localhost"


def ensure_embedded(address: str, name: str, test_task: bool) -> LocalServer:
    """Starts (once per process, per address and name) a server at ``address``, with a warning."""
    key = (address, name)
    if key in _embedded and _embedded[key].proc.poll() is None:
        return _embedded[key]
    if os.environ.get("SOFTROD_NO_EMBEDDED") == "1":
        raise ServerUnavailable(f"no softrod server at {address} and SOFTROD_NO_EMBEDDED=1")
    if not is_loopback_tcp(address):
        raise ServerUnavailable(f"no softrod server at {address}; an embedded one is only started on loopback TCP")
    log.warning("no softrod server answers at %s; starting an embedded one (stopped at exit)", address)
    srv = LocalServer(listen=address, name=name, test_task=test_task)
    _embedded[key] = srv
    return srv
