"""Runs a saved residual policy against any softrod server: the simulator (``softrod-server``) or the
real arm (``softrod-real serve``), unchanged — both speak docs/protocol.md.

    python env-server/python/examples/deploy.py --policy gravcomp.npz --connect tcp/127.0.0.1:7447 --episodes 1

The task id defaults to the one the policy was trained on (``--task`` names another with the same
observation and action shapes, e.g. the real arm's); the policy's training config overrides are sent
unless ``--no-policy-config`` (a real server may refuse simulator-only options). Prints one JSON line
per episode (mean error, tensions used) and, with ``--trace FILE``, writes every step as JSON lines.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

import softrod
from softrod.evaluate import EVAL_SEED_BASE, error_key, parse_config
from softrod.policy import Policy, PolicyError


def run(policy: Policy, task_id: str, connect, episodes: int, seed: int, config: dict, trace=None):
    """Runs ``episodes`` episodes of one env; yields a summary dict per episode."""
    env = softrod.make_vec(task_id, num_envs=1, connect=connect, **config)
    try:
        policy.check_env(env)
        key = error_key(env.spec_json["config"])
        steps = int(env.spec_json["max_episode_steps"])
        for e in range(episodes):
            obs, _ = env.reset(seed=seed + e)
            errors, tensions = [], []
            for k in range(steps):
                action = policy.act(obs)
                obs, reward, terminated, truncated, info = env.step(action)
                errors.append(float(info[key][0]))
                tensions.append(np.asarray(info["tension_plant"]).reshape(-1).tolist())
                if trace is not None:
                    trace.write(json.dumps({"episode": e, "step": k + 1, "action": action[0].tolist(),
                                            "tension_plant_n": tensions[-1], key: errors[-1],
                                            "reward": float(reward[0])}) + "\n")
                if terminated[0] or truncated[0]:
                    break
            t = np.asarray(tensions)
            yield {"episode": e, "seed": seed + e, "steps": len(errors), "mean_error_mm": float(np.mean(errors)),
                   "error_key": key, "tension_mean_n": t.mean(axis=0).tolist(),
                   "tension_max_n": t.max(axis=0).tolist()}
    finally:
        env.close()


def main(argv=None) -> int:
    """The command line; returns the exit status."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--policy", required=True, help="saved policy file (.npz)")
    p.add_argument("--connect", default=None, help="server endpoint, e.g. tcp/127.0.0.1:7447")
    p.add_argument("--task", default=None, help="task id (default: the policy's)")
    p.add_argument("--episodes", type=int, default=1)
    p.add_argument("--seed", type=int, default=EVAL_SEED_BASE)
    p.add_argument("--config", default=None, help="extra task config overrides as a JSON object")
    p.add_argument("--no-policy-config", action="store_true", help="do not send the policy's training config")
    p.add_argument("--trace", default=None, help="write every step to this JSON-lines file")
    a = p.parse_args(argv)
    try:
        policy = Policy.load(a.policy)
        config = {**({} if a.no_policy_config else policy.config), **parse_config(a.config)}
        trace = open(a.trace, "w") if a.trace else None
        try:
            for summary in run(policy, a.task or policy.task_id, a.connect, a.episodes, a.seed, config, trace):
                print(json.dumps(summary), flush=True)
        finally:
            if trace is not None:
                trace.close()
    except (PolicyError, softrod.ServerError, softrod.ServerUnavailable, ValueError, OSError) as e:
        print(f"deploy: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
