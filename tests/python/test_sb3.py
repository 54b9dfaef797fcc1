"""softrod.sb3.VecEnv meets Stable-Baselines3's VecEnv contract (checked without SB3; with SB3 installed,
SB3's own VecMonitor and PPO run on it and must see the episodes the adapter reports; without SB3 those
tests are skipped and say why), and examples/train_sb3.py saves a policy that acts as SB3 does."""

import csv
import sys
from pathlib import Path

import numpy as np
import pytest

import softrod
from softrod import evaluate, sb3
from softrod.policy import Policy

EXAMPLES = Path(__file__).resolve().parents[2] / "env-server" / "python" / "examples"
NEEDS_SB3 = "stable-baselines3 is not installed (the optional extra softrod[train]; scripts/setup.sh installs it)"


def test_sb3_contract(server, task_id):
    env = sb3.VecEnv(task_id, num_envs=4, connect=server.connect)
    assert env.num_envs == 4
    env.seed(5)
    obs = env.reset()
    assert obs.shape == (4, *env.observation_space.shape) and len(env.reset_infos) == 4
    env.seed(5)
    np.testing.assert_array_equal(env.reset(), obs)  # seed() is consumed by the next reset
    max_steps = env.venv.spec_json["max_episode_steps"]
    zeros = np.zeros((4, *env.action_space.shape), dtype=np.float32)
    done_seen = False
    for _ in range(max_steps + 1):
        env.step_async(zeros)
        obs, rew, dones, infos = env.step_wait()
        assert rew.dtype == np.float32 and dones.dtype == bool and len(infos) == 4
        for i in np.flatnonzero(dones):
            done_seen = True
            assert infos[i]["terminal_observation"].shape == env.observation_space.shape
            assert "TimeLimit.truncated" in infos[i]
    assert done_seen
    assert env.get_attr("task_id") == [task_id] * 4
    assert env.get_attr("task_id", indices=[1]) == [task_id]
    assert env.env_is_wrapped(object) == [False] * 4
    env.set_attr("custom_flag", 3)
    assert env.get_attr("custom_flag", indices=0) == [3]
    assert len(env.env_method("server_info", indices=[0])) == 1
    env.close()
    env.close()


def test_with_stable_baselines3(server, task_id):
    """With SB3 installed: the adapter is an SB3 VecEnv; SB3's VecMonitor sees whole episodes of exactly
    ``max_episode_steps`` whose returns are the sums of the rewards the adapter returned; and a PPO rollout
    that spans an episode end marks the episode starts where the truncations were."""
    pytest.importorskip("stable_baselines3", reason=NEEDS_SB3)
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecEnv as SB3VecEnv
    from stable_baselines3.common.vec_env import VecEnvWrapper, VecMonitor

    env = sb3.VecEnv(task_id, num_envs=2, connect=server.connect)
    assert isinstance(env, SB3VecEnv)
    max_steps = env.venv.spec_json["max_episode_steps"]
    monitor = VecMonitor(env)
    monitor.seed(1)
    monitor.reset()
    rng = np.random.default_rng(0)
    returns, episodes = np.zeros(2), []
    for _ in range(max_steps):
        actions = rng.uniform(-1, 1, (2, *env.action_space.shape)).astype(np.float32)
        _, rewards, dones, infos = monitor.step(actions)
        returns += rewards
        for i in np.flatnonzero(dones):
            episodes.append((infos[i]["episode"]["l"], infos[i]["episode"]["r"], returns[i]))
            returns[i] = 0.0
    monitor.close()
    assert [length for length, _, _ in episodes] == [max_steps, max_steps], episodes
    for _, logged, mine in episodes:
        assert logged == pytest.approx(mine, rel=1e-5, abs=2e-6)  # VecMonitor rounds to 6 decimals

    class RecordDones(VecEnvWrapper):
        def __init__(self, venv):
            super().__init__(venv)
            self.dones = []

        def reset(self):
            return self.venv.reset()

        def step_wait(self):
            obs, rewards, dones, infos = self.venv.step_wait()
            self.dones.append(dones.copy())
            return obs, rewards, dones, infos

    env = RecordDones(sb3.VecEnv(task_id, num_envs=2, connect=server.connect))
    n_steps = max_steps + 2
    model = PPO("MlpPolicy", env, n_steps=n_steps, batch_size=2 * n_steps, n_epochs=1, seed=0, verbose=0)
    model.learn(total_timesteps=2 * n_steps)
    env.close()
    assert model.num_timesteps == 2 * n_steps
    starts = model.rollout_buffer.episode_starts
    # An episode starts at the first step after the reset and after each end (truncation at max_steps, or
    # the task's own termination: the test task ends when a coordinate leaves its bound).
    want = np.zeros((n_steps, 2))
    want[0] = 1.0
    want[1:] = np.array(env.dones[:-1], dtype=float)
    np.testing.assert_array_equal(starts, want)
    assert np.all(want[1:max_steps + 1].sum(axis=0) >= 1)  # every env ended an episode in the rollout
    assert np.all(np.isfinite(model.rollout_buffer.rewards))


def test_train_sb3_saves_the_policy_sb3_acts_with(server, tmp_path):
    """A short PPO run of examples/train_sb3.py: the saved softrod policy's action equals SB3's deterministic
    action (through the saved VecNormalize statistics) on 100 observations of the task; the CSV log has a
    row per rollout, and softrod.evaluate runs the saved file."""
    pytest.importorskip("stable_baselines3", reason=NEEDS_SB3)
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    sys.path.insert(0, str(EXAMPLES))
    import train_sb3

    task = "softrod/GravComp-v1"
    config = {"episode_s": 0.2}  # 20-step episodes
    out = tmp_path / "ppo.npz"
    summary = train_sb3.train(task, str(out), timesteps=3 * 2 * 32, num_envs=2, connect=server.connect,
                              config=config, hidden=(16, 16), n_steps=32, batch_size=32, validate_every=1,
                              validation_episodes=2, stream=open("/dev/null", "w"))
    assert summary["timesteps"] == 192 and summary["rollouts"] == 3
    rows = list(csv.DictReader(open(summary["log_csv"])))
    assert [int(r["rollout"]) for r in rows] == [1, 2, 3]
    assert all(float(r["validation_error_mm"]) > 0 and float(r["wall_s"]) >= 0 for r in rows)
    assert min(float(r["validation_error_mm"]) for r in rows) == summary["validation_error_mm"]

    policy = Policy.load(out)
    venv = sb3.VecEnv(task, num_envs=4, connect=server.connect, **config)
    model = PPO.load(summary["sb3_model"], device="cpu")
    stats = VecNormalize.load(summary["sb3_vecnormalize"], venv)
    env = softrod.make_vec(task, num_envs=4, connect=server.connect, **config)
    obs, _ = env.reset(seed=evaluate.EVAL_SEED_BASE)
    rng = np.random.default_rng(0)
    seen = []
    for _ in range(25):  # 25 steps of 4 envs: 100 observations along random-residual episodes
        seen.append(obs)
        obs, *_ = env.step(rng.uniform(-1, 1, (4, *env.single_action_space.shape)).astype(np.float32))
    env.close()
    observations = np.concatenate(seen)
    assert observations.shape[0] == 100 and len(np.unique(observations, axis=0)) > 50
    want = train_sb3.sb3_action(model, stats, observations)
    got = policy.act(observations)
    assert np.max(np.abs(want)) > 1e-4  # a real, non-zero actor is compared
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-5)
    stats.close()

    report = evaluate.evaluate(task, [str(out)], episodes=2, seed=evaluate.EVAL_SEED_BASE,
                               connect=server.connect, num_envs=2)
    assert report["config"] == config and np.isfinite(report["results"][str(out)]["mean_error_mm"])
