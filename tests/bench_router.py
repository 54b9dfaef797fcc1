"""Throughput of one vector env sharded over 1 vs 2 softrod servers behind one Zenoh router, printing one
JSON object: per server count, env-steps/s of a batch of --num-envs (default 1024) stepped from Python
through the router, each server with --threads-per-server rayon threads (default 1: one server per core,
as one per machine would be). Everything runs on this machine over loopback, so the ratio is bounded by its
free cores; the load average before and after is printed with it.

    .venv/bin/python tests/bench_router.py [--task softrod/GravComp-v1] [--num-envs 1024] [--steps 50]
"""

from __future__ import annotations

import argparse
import json
import os
import platform

import softrod
from bench_client import bench_batch


def bench_servers(task: str, servers: int, num_envs: int, steps: int, threads: int) -> dict:
    with softrod.serve_router() as router:
        workers = [softrod.serve(name=f"worker-{k}", router=router.connect, threads=threads, test_task=True)
                   for k in range(servers)]
        try:
            names = softrod.discover_servers(router.connect)
            assert len(names) == servers, names
            return {"servers": servers, **bench_batch(task, router.connect, num_envs, steps, name=names)}
        finally:
            for w in workers:
                w.stop()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="softrod/GravComp-v1")
    ap.add_argument("--num-envs", type=int, default=1024)
    ap.add_argument("--steps", type=int, default=50, help="timed steps per server count (after as many warm-up steps, at most 100)")
    ap.add_argument("--threads-per-server", type=int, default=1)
    args = ap.parse_args()
    load_before = os.getloadavg()
    results = [bench_servers(args.task, n, args.num_envs, args.steps, args.threads_per_server) for n in (1, 2)]
    print(json.dumps({
        "task": args.task,
        "num_envs": args.num_envs,
        "threads_per_server": args.threads_per_server,
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                    "load_avg_before": load_before, "load_avg_after": os.getloadavg()},
        "results": results,
        "speedup_2_over_1": results[1]["env_steps_per_s"] / results[0]["env_steps_per_s"],
    }, indent=2))


if __name__ == "__main__":
    main()
