"""Client-side benchmark of softrod-server, printing one JSON object.

Measures, on this machine over loopback: env-steps/s from Python for batches of 1, 64 and 1024 (one
step query per batch step), the per-step round trip of a batch of 1, a softrod `info` query (JSON, no
env), and a bare Zenoh query baseline (a Python echo queryable in another process, same payload size as a
1-env step frame). Starts its own server unless --connect is given.

    .venv/bin/python tests/bench_client.py [--task softrod/LinearTest-v0] [--steps 2000] [--connect ENDPOINT]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import textwrap
import time

import numpy as np
import zenoh

import softrod
from softrod._connection import Connection, client_config
from softrod.server import free_loopback_endpoint

ECHO_KEY = "softrod/bench/echo"


def median_us(samples):
    return float(np.median(samples) * 1e6)


def p99_us(samples):
    return float(np.percentile(samples, 99) * 1e6)


def bench_batch(task, connect, num_envs, steps, **make_kwargs):
    venv = softrod.make_vec(task, num_envs=num_envs, connect=connect, **make_kwargs)
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(16, *venv.action_space.shape)).astype(np.float32)
    for k in range(min(100, steps)):  # warm-up
        venv.step(actions[k % 16])
    times = np.empty(steps)
    t_all = time.perf_counter()
    for k in range(steps):
        t0 = time.perf_counter()
        venv.step(actions[k % 16])
        times[k] = time.perf_counter() - t0
    wall = time.perf_counter() - t_all
    venv.close()
    return {"num_envs": num_envs, "steps": steps, "env_steps_per_s": num_envs * steps / wall,
            "step_median_us": median_us(times), "step_p99_us": p99_us(times)}


def bench_info(connect, n):
    conn = Connection(connect)
    for _ in range(100):
        conn.ping()
    times = np.empty(n)
    for k in range(n):
        t0 = time.perf_counter()
        conn.call("info")
        times[k] = time.perf_counter() - t0
    conn.close()
    return {"median_us": median_us(times), "p99_us": p99_us(times)}


def bench_bare_zenoh(n, payload_len):
    """A Python echo queryable (peer, its own process) and a client-mode getter, both loopback."""
    listen = free_loopback_endpoint()
    server = textwrap.dedent(f"""
        import json, time, zenoh
        c = zenoh.Config()
        c.insert_json5("mode", '"peer"')
        c.insert_json5("listen/endpoints", json.dumps([{listen!r}]))
        c.insert_json5("scouting/multicast/enabled", "false")
        c.insert_json5("scouting/gossip/enabled", "false")
        c.insert_json5("transport/shared_memory/enabled", "false")
        with zenoh.open(c) as s:
            q = s.declare_queryable({ECHO_KEY!r}, lambda query: query.reply(query.key_expr, query.payload))
            print("ready", flush=True)
            time.sleep(600)
    """)
    proc = subprocess.Popen([sys.executable, "-c", server], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        deadline = time.monotonic() + 10
        while True:
            try:
                session = zenoh.open(client_config(listen))
                break
            except Exception:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.05)
        querier = session.declare_querier(ECHO_KEY, timeout=10.0)
        payload = bytes(payload_len)
        for _ in range(100):
            querier.get(payload=payload).recv()
        times = np.empty(n)
        for k in range(n):
            t0 = time.perf_counter()
            querier.get(payload=payload).recv()
            times[k] = time.perf_counter() - t0
        querier.undeclare()
        session.close()
        return {"payload_bytes": payload_len, "median_us": median_us(times), "p99_us": p99_us(times)}
    finally:
        proc.kill()
        proc.wait()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="softrod/LinearTest-v0")
    ap.add_argument("--steps", type=int, default=2000, help="timed steps per batch size (batch 1024: steps/10)")
    ap.add_argument("--connect", default=None)
    args = ap.parse_args()
    srv = None
    connect = args.connect
    if connect is None:
        srv = softrod.serve(test_task=True)
        connect = srv.connect
    try:
        batches = [bench_batch(args.task, connect, n, args.steps if n < 1024 else max(args.steps // 10, 50))
                   for n in (1, 64, 1024)]
        info = bench_info(connect, args.steps)
        one_env_step_frame = 32 + 4 * int(np.prod(softrod.make_vec(args.task, 1, connect=connect).action_space.shape))
        bare = bench_bare_zenoh(args.steps, one_env_step_frame)
    finally:
        if srv is not None:
            srv.stop()
    out = {
        "task": args.task,
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "load_avg": os.getloadavg()},
        "batches": batches,
        "info_query": info,
        "bare_zenoh_query": bare,
        "step_overhead_over_bare_query_us": batches[0]["step_median_us"] - bare["median_us"],
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
