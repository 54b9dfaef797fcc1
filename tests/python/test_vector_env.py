"""softrod.make_vec: a gymnasium VectorEnv with the declared autoreset mode and gymnasium's info layout."""

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import softrod

NUM_ENVS = 64
STEPS = 1000


def test_64_envs_1000_random_steps_next_step(server, task_id):
    venv = softrod.make_vec(task_id, num_envs=NUM_ENVS, connect=server.connect, autoreset="next_step")
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    venv.action_space.seed(0)
    obs, info = venv.reset(seed=1)
    assert obs.shape == (NUM_ENVS, *venv.single_observation_space.shape) and obs.dtype == np.float32
    ended = np.zeros(NUM_ENVS, dtype=bool)
    episodes = 0
    for _ in range(STEPS):
        obs, rew, term, trunc, info = venv.step(venv.action_space.sample())
        assert obs.dtype == np.float32 and rew.shape == (NUM_ENVS,)
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rew))
        # Next-step autoreset: the step after an episode end is a reset step: reward 0, flags clear.
        assert np.all(rew[ended] == 0) and not np.any(term[ended] | trunc[ended])
        ended = term | trunc
        episodes += int(ended.sum())
        for name in (s["name"] for s in venv.spec_json["info_slices"]):
            assert info[name].shape[0] == NUM_ENVS and info["_" + name].all()
    assert venv.observation_space.contains(obs)
    stats = venv.server_info()[0]
    assert stats["env_steps_served"] == NUM_ENVS * STEPS
    assert stats["batches"] == 1 and stats["envs"] == NUM_ENVS
    venv.close()
    venv.close()


def test_same_step_final_obs_and_info(server, task_id):
    venv = softrod.make_vec(task_id, num_envs=8, connect=server.connect, autoreset="same_step")
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    venv.reset(seed=0)
    max_steps = venv.spec_json["max_episode_steps"]
    seen_final = False
    zeros = np.zeros(venv.action_space.shape, dtype=np.float32)
    for _ in range(max_steps + 1):
        obs, rew, term, trunc, info = venv.step(zeros)
        done = term | trunc
        if done.any():
            seen_final = True
            assert info["_final_obs"].tolist() == done.tolist()
            for k in np.flatnonzero(done):
                assert info["final_obs"][k].shape == venv.single_observation_space.shape
            for k in np.flatnonzero(~done):
                assert info["final_obs"][k] is None
            assert info["final_info"]["_" + venv.spec_json["info_slices"][0]["name"]].tolist() == done.tolist()
    assert seen_final, f"no episode ended within max_episode_steps + 1 = {max_steps + 1} steps"
    venv.close()


def test_per_env_seed_list_and_bad_autoreset(server, task_id):
    venv = softrod.make_vec(task_id, num_envs=3, connect=server.connect)
    a, _ = venv.reset(seed=[5, 6, 7])
    b, _ = venv.reset(seed=5)  # base 5 → 5, 6, 7
    np.testing.assert_array_equal(a, b)
    venv.close()
    with pytest.raises(ValueError, match="autoreset"):
        softrod.make_vec(task_id, num_envs=2, connect=server.connect, autoreset="disabled")


def test_reset_options_reach_the_task(server):
    # Task-specific options: the protocol test task takes {"x0": [...]} (one dict for all, or one per env).
    venv = softrod.make_vec("softrod/LinearTest-v0", num_envs=2, connect=server.connect)
    obs, _ = venv.reset(seed=0, options={"x0": [0.25, -0.5]})
    np.testing.assert_array_equal(obs[:, :2], [[0.25, -0.5], [0.25, -0.5]])
    obs, _ = venv.reset(options=[{"x0": [0.5, 0.5]}, {}])
    assert obs[0, :2].tolist() == [0.5, 0.5]
    with pytest.raises(softrod.ServerError) as e:
        venv.reset(options={"x1": [0, 0]})
    assert e.value.code == "invalid_request" and "x1" in e.value.message
    venv.close()
