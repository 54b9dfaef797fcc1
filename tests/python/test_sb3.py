"""softrod.sb3.VecEnv meets Stable-Baselines3's VecEnv contract (checked without SB3; with SB3 installed it
is also an SB3 VecEnv and a PPO rollout runs on it)."""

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


def test_with_stable_baselines3_if_installed(server, task_id):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecEnv as SB3VecEnv

    env = sb3.VecEnv(task_id, num_envs=2, connect=server.connect)
    assert isinstance(env, SB3VecEnv)
    PPO("MlpPolicy", env, n_steps=16, batch_size=16, n_epochs=1, verbose=0).learn(32)
    env.close()
