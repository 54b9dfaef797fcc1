"""Load test (not in the default suite): 32 concurrent clients, each in its own process with its own
batch, 10,000 steps each, over loopback, against one softrod-server. Bounded: every client stops at
--steps or --deadline-s, whichever comes first, and the run is killed after the deadline plus a grace.
Prints JSON: per-client throughput and latency percentiles, the fairness ratio (slowest / fastest
client), and the server's counters.

    .venv/bin/python tests/load_test.py [--clients 32] [--steps 10000] [--num-envs 1] [--deadline-s 600]
        [--hostile]

``--hostile`` adds one more process that attacks the server while the honest clients run: oversized
resets (9 MB, above --max-request-bytes), bursts of step requests on a batch with the most work per step
the limits allow (GravComp, envs × substeps at --max-step-work), and out-of-range makes; it reports how
many of each it sent and how the server answered.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import time

import numpy as np

import softrod
from softrod._connection import Connection


def client(idx, task, connect, num_envs, steps, deadline, out):
    venv = softrod.make_vec(task, num_envs=num_envs, connect=connect, embedded=False)
    venv.reset(seed=idx)
    rng = np.random.default_rng(idx)
    actions = rng.uniform(-1, 1, size=(8, *venv.action_space.shape)).astype(np.float32)
    lat = np.empty(steps)
    t_start = time.perf_counter()
    done = 0
    while done < steps and time.monotonic() < deadline:
        t0 = time.perf_counter()
        venv.step(actions[done % 8])
        lat[done] = time.perf_counter() - t0
        done += 1
    wall = time.perf_counter() - t_start
    venv.close()
    lat = lat[:done]
    out.put({"client": idx, "steps": done, "wall_s": wall, "steps_per_s": done / wall,
             "median_us": float(np.median(lat) * 1e6), "p99_us": float(np.percentile(lat, 99) * 1e6),
             "max_us": float(lat.max() * 1e6)})


def hostile(connect, stop_at, out):
    """Oversized and CPU-heavy requests until ``stop_at`` (monotonic); puts a summary of the answers."""
    import threading
    counts: dict[str, int] = {}
    lock = threading.Lock()

    def count(key):
        with lock:
            counts[key] = counts.get(key, 0) + 1

    def oversized():
        venv = softrod.make_vec("softrod/LinearTest-v0", num_envs=1, connect=connect, embedded=False)
        junk = {"junk": "A" * 9_000_000}
        while time.monotonic() < stop_at:
            try:
                venv.reset(options=junk)
                count("oversized_accepted")
            except softrod.ServerError as e:
                count(f"oversized_{e.code}")
            except softrod.ServerUnavailable:
                count("oversized_no_reply")
        venv.close()

    def heavy():
        # The most work one step may take under the default --max-step-work: 1024 envs x 1000 substeps.
        venv = softrod.make_vec("softrod/GravComp-v0", num_envs=1024, connect=connect, embedded=False,
                                substeps=1000, timeout_s=600)
        venv.reset(seed=0)
        a = np.zeros(venv.action_space.shape, dtype=np.float32)
        while time.monotonic() < stop_at:
            # A burst of queries on its own batch: they serialize on its lock, and hold pool slots.
            pending = [(s, s.conn.send("step", softrod._frames.encode_step(s.handle, a))) for s in venv._shards
                       for _ in range(2)]
            for _, p in pending:
                try:
                    p.result()
                    count("heavy_step_ok")
                except softrod.ServerError as e:
                    count(f"heavy_step_{e.code}")
                except softrod.ServerUnavailable:
                    count("heavy_step_no_reply")
        venv._closed = True  # do not wait for a close behind queued steps

    def out_of_range():
        while time.monotonic() < stop_at:
            try:
                softrod.make_vec("softrod/GravComp-v0", num_envs=1, connect=connect, embedded=False,
                                 substeps=4_000_000_000).close()
                count("huge_substeps_accepted")
            except softrod.ServerError as e:
                count(f"huge_substeps_{e.code}")
            time.sleep(0.05)

    threads = [threading.Thread(target=f, daemon=True) for f in (oversized, heavy, out_of_range)]
    for t in threads:
        t.start()
    while time.monotonic() < stop_at:  # the parent kills this process; the last snapshot is the report
        time.sleep(1.0)
        with lock:
            out.put(dict(counts))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="softrod/LinearTest-v0")
    ap.add_argument("--clients", type=int, default=32)
    ap.add_argument("--steps", type=int, default=10_000)
    ap.add_argument("--num-envs", type=int, default=1)
    ap.add_argument("--deadline-s", type=float, default=600.0)
    ap.add_argument("--connect", default=None)
    ap.add_argument("--hostile", action="store_true", help="add one attacking client (see above)")
    args = ap.parse_args()
    srv = None if args.connect else softrod.serve(test_task=True, max_batches=max(256, args.clients))
    connect = args.connect or srv.connect
    deadline = time.monotonic() + args.deadline_s
    ctx = mp.get_context("spawn")
    out = ctx.Queue()
    procs = [ctx.Process(target=client, args=(i, args.task, connect, args.num_envs, args.steps, deadline, out))
             for i in range(args.clients)]
    t0 = time.perf_counter()
    hostile_out = ctx.Queue()
    attacker = None
    try:
        for p in procs:
            p.start()
        if args.hostile:
            attacker = ctx.Process(target=hostile, args=(connect, deadline, hostile_out))
            attacker.start()
        results = [out.get(timeout=args.deadline_s + 120) for _ in procs]
        for p in procs:
            p.join(30)
        wall = time.perf_counter() - t0
        conn = Connection(connect)
        stats = conn.ping()
        conn.close()
        attack = None
        if attacker is not None:
            attacker.kill()  # the honest clients are done; stop the attack now
            attacker.join(10)
            while not hostile_out.empty():
                attack = hostile_out.get()
    finally:
        for p in procs + ([attacker] if attacker is not None else []):
            if p.is_alive():
                p.kill()
        if srv is not None:
            srv.stop()
    rates = [r["steps_per_s"] for r in results]
    total = sum(r["steps"] for r in results)
    print(json.dumps({
        "clients": args.clients, "steps_per_client": args.steps, "num_envs": args.num_envs,
        "completed_steps": total, "wall_s": wall, "aggregate_requests_per_s": total / wall,
        "aggregate_env_steps_per_s": total * args.num_envs / wall,
        "fairness_slowest_over_fastest": min(rates) / max(rates),
        "median_of_client_median_us": float(np.median([r["median_us"] for r in results])),
        "worst_client_p99_us": max(r["p99_us"] for r in results),
        "server": {k: stats[k] for k in ("env_steps_served", "step_requests_served", "batches")},
        "hostile": attack,
        "per_client": sorted(results, key=lambda r: r["client"]),
    }, indent=2))


if __name__ == "__main__":
    main()
