"""Residual learning end to end: the policy file format, the evaluation command, and a small ES training
run that must beat the feedforward on seeds it never saw (docs/tasks.md, "Learning").

The training test is the small version of docs/tasks.md's run: GravComp-v1, train_es's default flags, 1 s
episodes with the reference step in the first half, a fixed number of generations (not a wall-time budget, so
the run is the same on a slow machine) and fixed seeds; it must beat the stable feedforward by >= 10 % on
held-out seeds.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import softrod
from softrod import evaluate
from softrod.policy import FORMAT, Policy, PolicyError

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "env-server" / "python" / "examples"
sys.path.insert(0, str(EXAMPLES))
import train_es  # noqa: E402

GRAVCOMP = "softrod/GravComp-v0"
LATERAL = "softrod/GravCompLateral-v0"
#: The small training task: 1 s episodes, the reference step between 0.1 and 0.4 s (so that most of the
#: episode is spent near the new level, as in the full task), the full 0–8 N range.
#: The residual range is 50 mN: the plant balances near an unstable equilibrium, where 10 mN on one tendon
#: already doubles the error (docs/tasks.md, "Learning"), so the default 2 N range is far too coarse to search.
SMALL = {"episode_s": 1.0, "reference": {"time_min_s": 0.1, "time_max_s": 0.4}, "residual_scale_n": 0.05}
GRAVCOMP_V1 = "softrod/GravComp-v1"
#: The small training task on the stable feedforward: the same short episodes, the task's own residual range.
SMALL_V1 = {"episode_s": 1.0, "reference": {"time_min_s": 0.1, "time_max_s": 0.4}}


def served(srv, task):
    from conftest import require_served

    require_served(srv, task)


# -- the file format (no server) ------------------------------------------------------------------

def random_policy(hidden=(), seed=3) -> Policy:
    rng = np.random.default_rng(seed)
    p = Policy.zeros("softrod/GravComp-v0", rng.standard_normal(7), rng.uniform(0.5, 2.0, 7), 3, hidden,
                     config={"episode_s": 1.0}, rng=rng)
    return p.with_flat(rng.standard_normal(p.num_params()) * 0.3)


@pytest.mark.parametrize("hidden", [(), (5,), (4, 3)])
def test_policy_round_trip(tmp_path, hidden):
    p = random_policy(hidden)
    path = p.save(tmp_path / "p")
    assert path.name == "p.npz"
    q = Policy.load(path)
    assert (q.task_id, q.hidden, q.config) == (p.task_id, hidden, {"episode_s": 1.0})
    obs = np.random.default_rng(1).standard_normal((6, 7)) * 3
    # Same arrays, same arithmetic: bit-identical actions.
    np.testing.assert_array_equal(q.act(obs), p.act(obs))
    a = p.act(obs)
    assert a.dtype == np.float32 and a.shape == (6, 3) and np.all(np.abs(a) <= 1.0)


def test_linear_policy_is_the_formula():
    p = random_policy()
    obs = np.random.default_rng(2).standard_normal((4, 7))
    x = np.clip((obs - p.obs_mean) / p.obs_std, -5, 5)
    want = np.clip(x @ p.weights[0].T + p.biases[0], -1, 1)
    np.testing.assert_allclose(p.act(obs), want, rtol=0, atol=1e-7)  # float32 rounding of values <= 1


def test_zero_policy_is_the_feedforward():
    p = Policy.zeros(GRAVCOMP, np.zeros(7), np.ones(7), 3, (8,))
    np.testing.assert_array_equal(p.act(np.ones((2, 7))), np.zeros((2, 3), dtype=np.float32))


def test_bad_policy_files_are_named(tmp_path):
    with pytest.raises(PolicyError, match="does not exist"):
        Policy.load(tmp_path / "missing.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(PolicyError, match="not a softrod policy"):
        Policy.load(junk)
    other = tmp_path / "other.npz"
    np.savez(other, meta=np.array(json.dumps({"format": "something-else"})))
    with pytest.raises(PolicyError, match=FORMAT):
        Policy.load(other)
    with pytest.raises(PolicyError, match="layer 0"):
        Policy(GRAVCOMP, np.zeros(7), np.ones(7), [np.zeros((3, 6))], [np.zeros(3)])
    with pytest.raises(PolicyError, match="non-finite"):
        Policy(GRAVCOMP, np.zeros(7), np.ones(7), [np.full((3, 7), np.nan)], [np.zeros(3)])
    with pytest.raises(PolicyError, match=r"reads 7 observations .* has 9 observations"):
        random_policy().check_task(GRAVCOMP, 9, 3)


def test_truncated_policy_file_is_a_policy_error(tmp_path):
    """A policy file cut anywhere (an interrupted copy) is a PolicyError, never a raw BadZipFile/EOFError."""
    path = random_policy(hidden=(4,)).save(tmp_path / "p.npz")
    whole = path.read_bytes()
    cut = tmp_path / "cut.npz"
    for n in sorted({1, 10, 100, len(whole) // 3, len(whole) // 2, len(whole) - 30, len(whole) - 1}):
        cut.write_bytes(whole[:n])
        with pytest.raises(PolicyError, match="truncated or corrupt"):
            Policy.load(cut)


def test_save_replaces_the_file_whole(tmp_path):
    """save() writes beside the target and renames: no temporary file is left, and the old file is replaced."""
    path = tmp_path / "p.npz"
    random_policy(seed=1).save(path)
    second = random_policy(seed=2)
    second.save(path)
    assert [p.name for p in tmp_path.iterdir()] == ["p.npz"]
    np.testing.assert_array_equal(Policy.load(path).flat(), second.flat())


# -- evaluation and training over a server --------------------------------------------------------

def test_wrong_shape_policy_is_refused_by_evaluate(server, tmp_path, capsys):
    served(server, GRAVCOMP)
    path = random_policy().save(tmp_path / "small.npz")  # 7 observations; GravComp has more
    rc = evaluate.main(["--task", GRAVCOMP, "--policy", str(path), "--episodes", "1", "--no-compare",
                        "--connect", server.connect])
    assert rc == 2
    assert "reads 7 observations" in capsys.readouterr().err


def test_unknown_task_and_unsolvable_config_are_refused(server, capsys):
    served(server, GRAVCOMP)
    rc = evaluate.main(["--task", "softrod/NoSuchTask-v0", "--episodes", "1", "--connect", server.connect])
    assert rc == 2 and "NoSuchTask" in capsys.readouterr().err
    # A ceiling of 0.05 N is far below the thesis rod's gravity load (about 10 N on the linear tendon).
    cfg = json.dumps({"tension_max_n": 0.05, "reference": {"max_n": 0.05}})
    rc = evaluate.main(["--task", GRAVCOMP, "--episodes", "1", "--connect", server.connect, "--config", cfg])
    err = capsys.readouterr().err
    assert rc == 2 and "unsolvable" in err and "tension_max_n" in err, err


def test_evaluate_feedforward_beats_baseline(server, capsys):
    served(server, GRAVCOMP)
    rc = evaluate.main(["--task", GRAVCOMP, "--episodes", "4", "--num-envs", "4", "--seed", "1000000",
                        "--connect", server.connect, "--config", json.dumps(SMALL), "--json"])
    assert rc == 0
    report = json.loads(capsys.readouterr().out)
    ff, base = report["results"]["feedforward"], report["results"]["baseline"]
    assert report["mean_error_mm"] == ff["mean_error_mm"] and len(ff["per_episode_error_mm"]) == 4
    assert np.isclose(ff["std_error_mm"], np.std(ff["per_episode_error_mm"]), rtol=1e-12)
    # The feedforward compensates gravity: on these 1 s episodes the uncompensated rod is about 2.1x
    # further from the reference (measured 101 vs 47 mm); 1.5x leaves room for other seeds.
    assert base["mean_error_mm"] > 1.5 * ff["mean_error_mm"], report
    assert all(0.0 <= t <= 20.0 for t in ff["tension_max_n"]) and len(ff["tension_max_n"]) == 3


def test_es_training_with_default_flags_beats_the_stable_feedforward(server, tmp_path):
    """train_es with its default flags on GravComp-v1 (the stable feedforward) for a fixed number of generations:
    the saved policy lowers the held-out error by >= 10 % (measured 24.5 % with these seeds, in 70 s on a loaded
    2-core machine). Nothing is tuned here but the episode length and the generation count."""
    served(server, GRAVCOMP_V1)
    out = tmp_path / "gravcomp_v1_small.npz"
    summary = train_es.train(GRAVCOMP_V1, str(out), budget_s=1e9, connect=server.connect, config=SMALL_V1, seed=0,
                             max_generations=30, log=lambda m: None)
    assert summary["generations"] == 30 and Path(summary["policy"]).is_file()
    report = evaluate.evaluate(GRAVCOMP_V1, [str(out)], episodes=16, seed=evaluate.EVAL_SEED_BASE,
                               connect=server.connect, num_envs=16, config=SMALL_V1)
    ff = report["results"]["feedforward"]["mean_error_mm"]
    learned = report["results"][str(out)]["mean_error_mm"]
    reduction = 1.0 - learned / ff
    assert reduction >= 0.10, f"learned {learned:.3f} mm vs feedforward {ff:.3f} mm ({100 * reduction:.1f} %)"


def test_deploy_runs_a_saved_policy_against_a_server(server, tmp_path):
    served(server, GRAVCOMP)
    env = softrod.make_vec(GRAVCOMP, num_envs=1, connect=server.connect, **SMALL)
    obs_dim = env.single_observation_space.shape[0]
    env.close()
    path = Policy.zeros(GRAVCOMP, np.zeros(obs_dim), np.ones(obs_dim), 3, config=SMALL).save(tmp_path / "z.npz")
    trace = tmp_path / "trace.jsonl"
    out = subprocess.run([sys.executable, str(EXAMPLES / "deploy.py"), "--policy", str(path), "--connect",
                          server.connect, "--episodes", "1", "--trace", str(trace)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    episode = json.loads(out.stdout.strip().splitlines()[-1])
    steps = [json.loads(line) for line in trace.read_text().splitlines()]
    assert episode["steps"] == len(steps) == 100  # 1 s at the 10 ms control period
    # The zero residual is the feedforward alone: deploy reports what evaluate reports for it.
    report = evaluate.evaluate(GRAVCOMP, [], episodes=1, seed=evaluate.EVAL_SEED_BASE, connect=server.connect,
                               num_envs=1, config=SMALL)
    assert np.isclose(episode["mean_error_mm"], report["results"]["feedforward"]["mean_error_mm"], rtol=1e-6)


def test_lateral_tendon_pair_bends_the_plant_out_of_plane_and_mirrors(server):
    """GravCompLateral-v0 with the lateral pair and no fabrication error: with no residual the plant stays in the
    bending plane (y = 0, 3D error = X–Z error); pulling the +y tendon moves every plant marker toward +y, and
    pulling the mirrored -y tendon gives the mirror image (the model is symmetric about the x–z plane)."""
    served(server, LATERAL)
    cfg = {"episode_s": 0.3, "lateral_tendons": {}, "observe_markers": True,
           "randomization": {"tendon_offset_out_of_plane_m": 0.0}}
    env = softrod.make_vec(LATERAL, num_envs=3, connect=server.connect, **cfg)
    try:
        assert env.spec_json["config"]["reward"]["error_3d"] is True
        names = env.spec_json["action_names"]
        assert env.single_action_space.shape == (5,) and len(names) == 5
        pos, neg = names.index("residual_lateral_pos"), names.index("residual_lateral_neg")
        actions = np.zeros((3, 5), dtype=np.float32)
        actions[1, pos] = actions[2, neg] = 1.0
        env.reset(seed=[7, 7, 7])  # the same reference for all three
        for _ in range(20):
            obs, _, _, _, info = env.step(actions)
        markers = obs[:, evaluate.obs_slice(env, "markers_plant")].reshape(3, -1, 3)
    finally:
        env.close()
    still, left, right = markers
    np.testing.assert_allclose(still[:, 1], 0.0, atol=1e-7)
    np.testing.assert_allclose(info["error_3d_mm"][0], info["error_xz_mm"][0], rtol=1e-5)
    assert np.all(left[:, 1] > 0.0) and left[-1, 1] > 1e-3, f"+y pull: marker y {left[:, 1]} m"
    np.testing.assert_allclose(right[:, 1], -left[:, 1], rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(right[:, [0, 2]], left[:, [0, 2]], rtol=1e-4, atol=1e-7)
    assert info["error_3d_mm"][1] > info["error_xz_mm"][1] + 1.0


def test_lateral_fabrication_errors_move_the_plant_out_of_plane(server):
    """The default GravCompLateral-v0 draws out-of-plane tendon offsets per episode (σ = 1 mm): they show in the
    info and, under the feedforward's tensions, bend the plant out of plane, so the 3D error exceeds the X–Z one;
    GravComp-v0 (planar) has no such error."""
    served(server, LATERAL)
    lateral = softrod.make_vec(LATERAL, num_envs=1, connect=server.connect, episode_s=0.3)
    planar = softrod.make_vec(GRAVCOMP, num_envs=1, connect=server.connect, episode_s=0.3)
    try:
        _, info0 = lateral.reset(seed=11)
        _, pinfo0 = planar.reset(seed=11)
        for _ in range(20):
            _, _, _, _, info = lateral.step(np.zeros((1, 3), dtype=np.float32))
            _, _, _, _, pinfo = planar.step(np.zeros((1, 3), dtype=np.float32))
    finally:
        lateral.close()
        planar.close()
    assert info0["dr_out_of_plane_rms_mm"][0] > 0.1 and pinfo0["dr_out_of_plane_rms_mm"][0] == 0.0
    assert info["error_3d_mm"][0] > info["error_xz_mm"][0] + 0.1, info
    np.testing.assert_allclose(pinfo["error_3d_mm"][0], pinfo["error_xz_mm"][0], rtol=1e-5)
