"""gymnasium.make of a softrod task gives an Env that passes gymnasium's check_env with no warnings, and whose
docstring's claims (rewards, seeding, episode end, arguments) hold."""

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import softrod  # registers the ids


def test_check_env_passes_without_warnings(server, task_id):
    env = gymnasium.make(task_id, connect=server.connect)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    msgs = [str(w.message) for w in caught]
    assert msgs == [], msgs
    env.close()
    env.close()  # twice is fine


def test_spaces_and_info_keys(server, task_id):
    env = gymnasium.make(task_id, connect=server.connect)
    u = env.unwrapped
    assert env.action_space.dtype == np.float32
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    assert np.all(np.isfinite(env.observation_space.low)) and np.all(np.isfinite(env.observation_space.high))
    obs, info0 = env.reset(seed=3)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    obs, r, term, trunc, info1 = env.step(env.action_space.sample())
    assert set(info0) == set(info1) == {s["name"] for s in u.spec_json["info_slices"]}
    assert isinstance(r, float) and np.isfinite(r)
    env.close()


def rollout(env, seed, steps):
    """Observations of ``steps`` zero-action steps after ``reset(seed=seed)`` (``seed=None``: continue)."""
    obs = [env.reset(seed=seed)[0]]
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    for _ in range(steps):
        obs.append(env.step(zero)[0])
    return np.array(obs)


def test_docstring_sections_hold(server, task_id):
    """The class docstring has gymnasium's sections, and what each one says is true of every served task."""
    doc = softrod.SoftrodEnv.__doc__
    for section in ("## Description", "## Action and Observation Space", "## Rewards", "## Starting State",
                    "## Episode End", "## Arguments", "## Version History"):
        assert section in doc, section
    env = gymnasium.make(task_id, connect=server.connect)
    u = env.unwrapped
    try:
        # Description: the spaces are the server's spec, not written twice.
        assert env.observation_space.shape == tuple(u.spec_json["observation_space"]["shape"])
        # Rewards: the info's reward_* terms are the reward.
        _, info = env.reset(seed=3)
        terms = [k for k in info if k.startswith("reward_")]
        assert terms, info
        for _ in range(5):
            _, r, _, _, info = env.step(env.action_space.sample())
            assert r == pytest.approx(sum(float(info[k]) for k in terms), rel=1e-5, abs=1e-7)
        # Starting State: reset(seed=s) repeats exactly; reset() continues the stream (another episode).
        steps = min(100, u.spec_json["max_episode_steps"])
        first = rollout(env, 3, steps)
        np.testing.assert_array_equal(rollout(env, 3, steps), first)
        assert not np.array_equal(rollout(env, None, steps), first)
        # Episode End: truncation exactly at max_episode_steps, and no termination before it.
        env.reset(seed=4)
        zero = np.zeros(env.action_space.shape, dtype=np.float32)
        ends = [env.step(zero)[2:4] for _ in range(u.spec_json["max_episode_steps"])]
        assert [t for t, _ in ends] == [False] * len(ends)
        assert [tr for _, tr in ends] == [False] * (len(ends) - 1) + [True]
    finally:
        env.close()
    # Arguments: config overrides are keywords checked by the server; an unknown render mode is refused
    # (rendering itself: test_render.py).
    with pytest.raises(softrod.ServerError, match="no_such_option"):
        gymnasium.make(task_id, connect=server.connect, no_such_option=1)
    with pytest.raises(ValueError, match="render_mode"):
        softrod.SoftrodEnv(task_id, connect=server.connect, render_mode="ansi")
