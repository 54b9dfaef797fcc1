"""softrod.sb3.VecEnv meets Stable-Baselines3's VecEnv contract (checked without SB3; with SB3 installed,
SB3's own VecMonitor and PPO run on it and must see the episodes the adapter reports; without SB3 that
test is skipped and says why)."""

import numpy as np
import pytest

from softrod import sb3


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
    pytest.importorskip("stable_baselines3", reason="stable-baselines3 is not installed (optional: "
                                                    "`pip install stable-baselines3` runs this test)")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecEnv as SB3VecEnv
    from stable_baselines3.common.vec_env import VecMonitor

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

    env = sb3.VecEnv(task_id, num_envs=2, connect=server.connect)
    n_steps = max_steps + 2
    model = PPO("MlpPolicy", env, n_steps=n_steps, batch_size=2 * n_steps, n_epochs=1, seed=0, verbose=0)
    model.learn(total_timesteps=2 * n_steps)
    env.close()
    assert model.num_timesteps == 2 * n_steps
    starts = model.rollout_buffer.episode_starts
    want = np.zeros((n_steps, 2))
    want[0] = want[max_steps] = 1.0  # the first step after the reset, and after each truncation
    np.testing.assert_array_equal(starts, want)
    assert np.all(np.isfinite(model.rollout_buffer.rewards))
