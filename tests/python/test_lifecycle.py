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


def alive(pid: int) -> bool:
    """True while ``pid`` runs (a zombie child of ours counts as gone)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(") ", 1)[1][0] != "Z"
    except FileNotFoundError:
        return False


def test_embedded_server_dies_with_a_killed_parent():
    """SIGKILL of the Python process that started the embedded server: no atexit runs, yet the server
    exits (its stdin pipe closes) and frees the port within a few seconds."""
    address = free_loopback_endpoint()
    script = textwrap.dedent(f"""
        import softrod, time
        venv = softrod.make_vec("softrod/LinearTest-v0", num_envs=2, connect={address!r})
        venv.reset(seed=0)
        print(list(softrod.server._embedded.values())[0].proc.pid, flush=True)
        time.sleep(60)
    """)
    env = {**os.environ, "SOFTROD_NO_EMBEDDED": "0"}
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                             text=True, env=env)
    try:
        pid = int(child.stdout.readline().strip())
        assert alive(pid)
        child.send_signal(signal.SIGKILL)
        child.wait(10)
        t0 = time.monotonic()
        while alive(pid):
            assert time.monotonic() - t0 < 5.0, "the embedded server outlived its SIGKILLed parent by 5 s"
            time.sleep(0.05)
    finally:
        child.kill()


def test_protocol_mismatch_names_both_versions():
    """The client refuses a server of another protocol version with both versions in the message."""
    from softrod._connection import PROTOCOL_VERSION, check_protocol
    with softrod.serve(test_task=True) as srv:
        conn = Connection(srv.connect, srv.name)
        try:
            info_ = conn.ping()
            assert check_protocol(info_, conn)["protocol"] == PROTOCOL_VERSION
            try:
                check_protocol({**info_, "protocol": PROTOCOL_VERSION + 1}, conn)
                raise AssertionError("a mismatch was accepted")
            except softrod.ProtocolMismatch as e:
                assert f"protocol {PROTOCOL_VERSION + 1}" in str(e)
                assert f"this client speaks protocol {PROTOCOL_VERSION}" in str(e)
        finally:
            conn.close()


def test_sigterm_during_a_long_step_stops_within_seconds(make_server):
    """SIGTERM while a batch is in a long step (GravComp at many substeps): the server exits within a few
    seconds instead of waiting for the step."""
    srv = make_server(extra_args=["--max-step-work", "100000000"])
    if "softrod/GravComp-v0" not in [t["id"] for t in Connection(srv.connect, srv.name).call_json("tasks")["tasks"]]:
        return
    import numpy as np
    venv = softrod.make_vec("softrod/GravComp-v0", num_envs=512, connect=srv.connect, substeps=1000, timeout_s=120)
    try:
        venv.reset(seed=0)
        pending = [(s, s.conn.send("step", softrod._frames.encode_step(s.handle, np.zeros((512, 3), np.float32))))
                   for s in venv._shards]
        time.sleep(1.0)  # the step (512 envs × 1000 substeps: many seconds) is running
        t0 = time.monotonic()
        srv.proc.send_signal(signal.SIGTERM)
        srv.proc.wait(30)
        took = time.monotonic() - t0
        assert took < 6.0, f"the server took {took:.1f} s to stop during a step"
        del pending
    finally:
        venv._closed = True
