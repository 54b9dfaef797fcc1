"""gymnasium.make of a softrod task gives an Env that passes gymnasium's check_env with no warnings."""

import warnings

import gymnasium
import numpy as np
from gymnasium.utils.env_checker import check_env

import softrod  # noqa: F401  (registers the ids)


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


def test_docstring_has_gymnasium_sections():
    doc = softrod.SoftrodEnv.__doc__
    for section in ("## Description", "## Action and Observation Space", "## Rewards", "## Starting State",
                    "## Episode End", "## Arguments", "## Version History"):
        assert section in doc, section
