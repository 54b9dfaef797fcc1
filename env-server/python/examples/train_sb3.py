"""Trains a residual policy with Stable-Baselines3's PPO (needs ``pip install stable-baselines3``, i.e. torch)
and exports it to the softrod policy format (softrod/policy.py) that ``python -m softrod.evaluate`` and
``examples/deploy.py`` load.

    python env-server/python/examples/train_sb3.py --task softrod/GravComp-v0 --out gravcomp_ppo.npz --timesteps 200000

PPO's actor (SB3's default for PPO: tanh MLP, ``net_arch`` given by ``--hidden``) and its ``VecNormalize``
observation statistics map one to one onto the saved format: ``obs_std = sqrt(var + eps)``, the clip is
``softrod.policy.OBS_CLIP``, the tanh hidden layers, then the linear ``action_net`` (the deterministic action,
clipped to [-1, 1] as SB3 clips it). Rewards are normalized for learning only.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from softrod.evaluate import parse_config
from softrod.policy import OBS_CLIP, Policy, observation_names


def export(model, vecnorm, task_id: str, spec: dict, config: dict) -> Policy:
    """The softrod :class:`Policy` equal to ``model``'s deterministic actor under ``vecnorm``'s frozen
    observation normalization."""
    import torch

    layers = [m for m in model.policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    acts = [m for m in model.policy.mlp_extractor.policy_net if not isinstance(m, torch.nn.Linear)]
    if any(not isinstance(a, torch.nn.Tanh) for a in acts):
        raise ValueError("the exported actor must use tanh activations (PPO's default activation_fn)")
    layers.append(model.policy.action_net)
    weights = [lin.weight.detach().cpu().numpy().astype(np.float64) for lin in layers]
    biases = [lin.bias.detach().cpu().numpy().astype(np.float64) for lin in layers]
    mean = np.asarray(vecnorm.obs_rms.mean, dtype=np.float64)
    std = np.sqrt(np.asarray(vecnorm.obs_rms.var, dtype=np.float64) + vecnorm.epsilon)
    return Policy(task_id, mean, std, weights, biases, observation_names(spec), config)


def main(argv=None) -> int:
    """The command line; returns the exit status."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", required=True)
    p.add_argument("--out", required=True, help="policy file to write (.npz)")
    p.add_argument("--timesteps", type=int, default=200_000)
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--connect", default=None)
    p.add_argument("--config", default=None, help="task config overrides as a JSON object")
    p.add_argument("--hidden", default="64,64", help="actor/critic hidden sizes")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    try:
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import VecNormalize
    except ImportError:
        print("train_sb3: needs stable-baselines3 (pip install stable-baselines3); the numpy-only trainer is "
              "train_es.py", file=sys.stderr)
        return 2
    from softrod import sb3

    config = parse_config(a.config)
    hidden = [int(h) for h in a.hidden.split(",") if h.strip()]
    venv = sb3.VecEnv(a.task, num_envs=a.num_envs, connect=a.connect, **config)
    env = VecNormalize(venv, norm_obs=True, norm_reward=True, clip_obs=OBS_CLIP)
    env.seed(a.seed)
    model = PPO("MlpPolicy", env, seed=a.seed, n_steps=256, batch_size=1024, learning_rate=3e-4,
                policy_kwargs={"net_arch": {"pi": hidden, "vf": hidden}, "log_std_init": -1.5}, verbose=1)
    model.learn(total_timesteps=a.timesteps)
    policy = export(model, env, a.task, venv.venv.spec_json, config)
    # The export must act as SB3 does: compare on the observations of one reset.
    obs = venv.reset()
    want = np.clip(model.predict(env.normalize_obs(obs), deterministic=True)[0], -1, 1)
    got = policy.act(obs)
    gap = float(np.max(np.abs(want - got)))
    if gap > 1e-4:  # float32 torch vs float64 numpy: agreement to ~1e-6 is expected
        print(f"train_sb3: the exported policy differs from SB3's by {gap:.2e}", file=sys.stderr)
        return 1
    path = policy.save(a.out)
    env.close()
    print(json.dumps({"policy": str(path), "timesteps": a.timesteps, "export_max_gap": gap}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
