"""The -v1 tasks and the analytic controllers from Python: the static optimum as an evaluation policy, and a
policy trained on one task version refused on another (docs/tasks.md, "Version history")."""

import numpy as np
import pytest

from softrod.evaluate import evaluate
from softrod.policy import Policy, PolicyError

from conftest import require_served


def test_static_optimal_beats_the_stable_feedforward(server):
    """On GravComp-v1 the static-optimal controller lowers the held-out error well below the feedforward's
    (measured 10.8 against 16.5 mm over 32 episodes; asserted: at least 20 % on 4 one-second episodes)."""
    task = require_served(server, "softrod/GravComp-v1")
    report = evaluate(task, ["feedforward", "static_optimal"], episodes=4, seed=1_000_000,
                      connect=server.connect, num_envs=4, config={"episode_s": 1.5}, compare=False)
    ff = report["results"]["feedforward"]["mean_error_mm"]
    opt = report["results"]["static_optimal"]["mean_error_mm"]
    assert report["results"]["static_optimal"]["failed_episodes"] == 0
    assert opt < 0.8 * ff, (opt, ff)


def test_policy_of_another_version_is_refused_naming_both_ids(server, tmp_path):
    v0 = require_served(server, "softrod/GravComp-v0")
    v1 = require_served(server, "softrod/GravComp-v1")
    obs_dim, act_dim = 21, 3
    path = Policy.zeros(v0, np.zeros(obs_dim), np.ones(obs_dim), act_dim).save(tmp_path / "v0.npz")
    with pytest.raises(PolicyError) as e:
        evaluate(v1, [str(path)], episodes=1, seed=1_000_000, connect=server.connect, num_envs=1)
    assert v0 in str(e.value) and v1 in str(e.value)


def test_static_optimal_refuses_a_reference_it_cannot_tabulate(server):
    """A ramp reference cannot be tabulated: the make request fails naming the reference type."""
    import softrod

    task = require_served(server, "softrod/GravComp-v1")
    ramp = {"type": "ramp", "start_s": 0.0, "end_s": 1.0, "from_n": [0.0], "to_n": [2.0]}
    with pytest.raises(softrod.ServerError) as e:
        softrod.make_vec(task, num_envs=1, connect=server.connect, controller="static_optimal", reference=ramp)
    assert "`ramp`" in str(e.value)


def test_lateral_v2_feedforward_does_not_co_contract_the_lateral_pair(server):
    """GravCompLateral-v1's undamped allocation loads both lateral tendons to the 20 N ceiling in some episodes
    (the pair's co-contraction barely moves a controlled row); -v2's damped allocation never pulls both at once,
    and its feedforward alone is closer to the reference on the same episodes (measured over these 8 seeds:
    57 against 26 mm)."""
    import softrod

    seeds = list(range(1_000_000, 1_000_008))
    results = {}
    for version in ("v1", "v2"):
        task = require_served(server, f"softrod/GravCompLateral-{version}")
        env = softrod.make_vec(task, num_envs=len(seeds), connect=server.connect, episode_s=0.6)
        try:
            env.reset(seed=seeds)
            errors = []
            for _ in range(60):
                _, _, _, _, info = env.step(np.zeros((len(seeds), 5), dtype=np.float32))
                errors.append(info["error_3d_mm"])
            lateral = np.asarray(info["tension_plant"])[:, 3:5]
        finally:
            env.close()
        results[version] = (np.min(lateral, axis=1), float(np.mean(errors)))
    both_v1, error_v1 = results["v1"]
    both_v2, error_v2 = results["v2"]
    assert np.max(both_v1) > 15.0, f"v1 no longer co-contracts: {both_v1}"
    assert np.all(both_v2 < 1e-9), f"v2 pulls both lateral tendons: {both_v2}"
    assert error_v2 < 0.7 * error_v1, (error_v2, error_v1)
