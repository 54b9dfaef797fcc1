"""Starting a local ``softrod-server``: explicitly with :func:`serve` (listening, or behind a router of
:func:`serve_router`), or as the embedded default when nothing answers at the address a client was given
(then the client warns and stops it at exit). The binary: :func:`find_server_binary` (the wheel's own first)."""

from __future__ import annotations

import atexit
import importlib.metadata
import logging
import os
import shutil
import signal
import socket
import subprocess
import time
from pathlib import Path

from ._connection import DEFAULT_NAME, Connection, check_protocol, open_session
from .errors import ServerUnavailable

log = logging.getLogger("softrod")

BINARY = "softrod-server"
#: How long a started server may take to answer its first ``info`` query.
STARTUP_TIMEOUT_S = 20.0
#: How long a stopping server gets after SIGTERM before SIGKILL.
STOP_TIMEOUT_S = 5.0


def wheel_binary() -> Path | None:
    """The ``softrod-server`` this package's wheel installed (in the environment's scripts directory, as
    its RECORD lists it), or None when this ``softrod`` is not an installed wheel (a checkout, an editable
    install, or a wheel built without the server). Raises FileNotFoundError / PermissionError naming the
    path when the wheel lists the binary but it is gone or not executable."""
    try:
        dist = importlib.metadata.distribution("softrod")
    except importlib.metadata.PackageNotFoundError:
        return None
    files = dist.files or []
    here = Path(__file__).resolve()
    # Another installed softrod (e.g. a wheel under a checkout on sys.path) is not the package running now.
    if not any(Path(dist.locate_file(f)).resolve() == here for f in files if f.name == "server.py"):
        return None
    bundled = [Path(dist.locate_file(f)).resolve() for f in files if f.name == BINARY]
    if not bundled:
        return None
    path = bundled[0]
    fix = (f"reinstall the wheel (`pip install --force-reinstall softrod-{dist.version}-*.whl`), "
           f"or set SOFTROD_SERVER to a softrod-server binary")
    if not path.is_file():
        raise FileNotFoundError(f"the softrod wheel's {BINARY} is missing at {path}; {fix}")
    if not os.access(path, os.X_OK):
        raise PermissionError(f"the softrod wheel's {BINARY} at {path} is not executable; "
                              f"`chmod +x {path}`, or {fix}")
    return path


def checkout_binaries() -> list[Path]:
    """Where a checkout's build puts the server: ``$SOFTROD_TARGET_DIR/softrod-server``, then the
    workspace's ``target/release/softrod-server`` (found by walking up to its ``Cargo.toml``)."""
    candidates = []
    target = os.environ.get("SOFTROD_TARGET_DIR")
    if target:
        candidates.append(Path(target) / BINARY)
    for parent in Path(__file__).resolve().parents:
        if (parent / "Cargo.toml").is_file() and (parent / "env-server").is_dir():
            candidates.append(parent / "target" / "release" / BINARY)
            break
    return candidates


def find_server_binary() -> str:
    """``$SOFTROD_SERVER``, else the binary of the installed wheel, else a checkout's build
    (:func:`checkout_binaries`), else ``softrod-server`` on PATH. Raises FileNotFoundError naming where it
    looked (and, for a broken wheel, the missing or non-executable path and how to fix it)."""
    tried = []
    env = os.environ.get("SOFTROD_SERVER")
    if env:
        if os.access(env, os.X_OK):
            return env
        tried.append(f"$SOFTROD_SERVER={env}")
    bundled = wheel_binary()
    if bundled is not None:
        return str(bundled)
    for c in checkout_binaries():
        if os.access(c, os.X_OK):
            return str(c)
        tried.append(str(c))
    on_path = shutil.which(BINARY)
    if on_path:
        return on_path
    tried.append("PATH")
    raise FileNotFoundError(f"{BINARY} not found (looked in: {', '.join(tried)}); install the softrod wheel "
                            f"(./scripts/build_wheel.sh), build it with "
                            f"`cargo build --release -p softrod-server`, or set SOFTROD_SERVER")


def free_loopback_endpoint() -> str:
    """A ``tcp/127.0.0.1:<port>`` endpoint with a port that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


class ChildProcess:
    """A ``softrod-server`` child started with ``args`` (after the binary), ready once ``probe`` (called
    until it stops raising ServerUnavailable) succeeds; a context manager that stops it. It exits when its
    stdin pipe closes, i.e. when this process ends in any way (SIGKILL too)."""

    def __init__(self, args: list[str], probe, what: str, binary: str | None = None, log_file=None):
        self.args = [binary or find_server_binary(), *args, "--exit-on-stdin-close"]
        self.proc = subprocess.Popen(self.args, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                     stderr=log_file if log_file is not None else subprocess.DEVNULL)
        try:
            self._wait_ready(probe, what)
        except BaseException:
            self.stop()
            raise

    def _wait_ready(self, probe, what: str):
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        last = None
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"{self.args[0]} exited with code {self.proc.returncode} at startup "
                                   f"(args: {' '.join(self.args[1:])})")
            try:
                probe()
                return
            except ServerUnavailable as e:
                last = e
                time.sleep(0.05)
        raise TimeoutError(f"{what} did not answer within {STARTUP_TIMEOUT_S} s: {last}")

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


class LocalRouter(ChildProcess):
    """``softrod-server --route-only``: a Zenoh router at ``listen`` that servers started with
    ``router=`` join and clients connect to (docs/protocol.md, "Several servers behind a router")."""

    def __init__(self, listen: str | None = None, binary: str | None = None, log_file=None):
        self.listen = listen or free_loopback_endpoint()
        super().__init__(["--route-only", "--listen", self.listen], lambda: open_session(self.listen).close(),
                         f"the softrod router at {self.listen}", binary, log_file)

    @property
    def connect(self) -> str:
        """The endpoint servers and clients connect to."""
        return self.listen


class LocalServer(ChildProcess):
    """A ``softrod-server`` child process listening at ``listen``, or, with ``router``, a Zenoh client of
    that router (listening nowhere, reached through it); a context manager that stops it on exit."""

    def __init__(self, listen: str | None = None, name: str = DEFAULT_NAME, test_task: bool = False,
                 threads: int | None = None, idle_timeout_s: float | None = None,
                 max_envs_per_batch: int | None = None, max_batches: int | None = None,
                 extra_args: list[str] | None = None, binary: str | None = None, log_file=None,
                 router: str | None = None):
        if router is not None and listen is not None:
            raise ValueError("give listen= or router=, not both: a server behind a router listens nowhere")
        self.router = router
        self.listen = None if router is not None else (listen or free_loopback_endpoint())
        self.name = name
        where = ["--mode", "client", "--connect", router] if router is not None else ["--listen", self.listen]
        args = [*where, "--name", name]
        if test_task:
            args.append("--test-task")
        for flag, v in (("--threads", threads), ("--idle-timeout-s", idle_timeout_s),
                        ("--max-envs-per-batch", max_envs_per_batch), ("--max-batches", max_batches)):
            if v is not None:
                args += [flag, str(v)]
        args += extra_args or []
        super().__init__(args, self._ping, f"softrod-server {name!r} at {self.connect}", binary, log_file)

    def _ping(self):
        conn = Connection(self.connect, self.name, timeout_s=2.0)
        try:
            check_protocol(conn.ping(), conn)
        finally:
            conn.close()

    @property
    def connect(self) -> str:
        """The endpoint clients connect to (the router's, for a server behind one)."""
        return self.router if self.router is not None else self.listen


def serve(**kwargs) -> LocalServer:
    """Starts a local softrod-server (keyword arguments of :class:`LocalServer`) and waits until it
    answers. Use as a context manager: ``with softrod.serve(test_task=True) as srv: ... srv.connect``."""
    return LocalServer(**kwargs)


def serve_router(**kwargs) -> LocalRouter:
    """Starts a local Zenoh router (keyword arguments of :class:`LocalRouter`) and waits until it accepts
    sessions: ``with softrod.serve_router() as r: softrod.serve(name="w1", router=r.connect) ...``."""
    return LocalRouter(**kwargs)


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
