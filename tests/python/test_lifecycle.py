"""Batch lifecycle: a client killed mid-episode leaves its batch behind, and the server frees it after
the idle timeout; the embedded default starts a server when nothing answers and stops it at exit."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import softrod
from softrod._connection import Connection
from softrod.server import free_loopback_endpoint

IDLE_TIMEOUT_S = 1.0
#: The reaper runs every idle_timeout / 4; allow the timeout plus generous slack on a loaded 2-core box.
FREED_WITHIN_S = IDLE_TIMEOUT_S + 4.0


def info(srv):
    conn = Connection(srv.connect, srv.name)
    try:
        return conn.ping()
    finally:
        conn.close()


def test_killed_client_batch_freed_after_idle_timeout(make_server, task_id):
    srv = make_server(idle_timeout_s=IDLE_TIMEOUT_S)
    script = textwrap.dedent(f"""
        import numpy as np, softrod, sys, time
        venv = softrod.make_vec({task_id!r}, num_envs=4, connect={srv.connect!r})
        venv.reset(seed=0)
        for _ in range(3):
            venv.step(np.zeros(venv.action_space.shape, dtype=np.float32))
        print("stepping", flush=True)
        time.sleep(60)
    """)
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "stepping"
        assert info(srv)["batches"] == 1
        child.send_signal(signal.SIGKILL)  # no close request is ever sent
        child.wait(10)
        t0 = time.monotonic()
        while info(srv)["batches"] != 0:
            assert time.monotonic() - t0 < FREED_WITHIN_S, "the idle batch was not freed"
            time.sleep(0.1)
        elapsed = time.monotonic() - t0
        assert elapsed >= IDLE_TIMEOUT_S * 0.5, f"freed after {elapsed:.2f} s, before the idle timeout"
        assert info(srv)["batches_reaped"] == 1
    finally:
        child.kill()


def test_embedded_server_started_and_stopped_at_exit():
    address = free_loopback_endpoint()
    script = textwrap.dedent(f"""
        import softrod
        venv = softrod.make_vec("softrod/LinearTest-v0", num_envs=2, connect={address!r})
        venv.reset(seed=0)
        print(list(softrod.server._embedded.values())[0].proc.pid, flush=True)
    """)
    env = {**os.environ, "SOFTROD_NO_EMBEDDED": "0"}
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "starting an embedded one" in out.stderr
    pid = int(out.stdout.strip())
    try:
        os.kill(pid, 0)
        alive = True
    except ProcessLookupError:
        alive = False
    assert not alive, "the embedded server outlived its client"


def test_serve_context_manager_stops_the_server():
    with softrod.serve(test_task=True) as srv:
        assert info(srv)["protocol"] == 1
        proc = srv.proc
    assert proc.poll() is not None
