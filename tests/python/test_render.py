"""render_mode="rgb_array" draws the server's real state (backbones and markers from the task's opt-in
render outputs, tensions as bars) without changing what the env returns; gymnasium's RecordVideo makes a
video of it; without matplotlib, or without a display for "human", the error says what to do."""

import sys

import gymnasium
import numpy as np
import pytest

import softrod  # registers the ids
from softrod import render
from conftest import require_served

pytest.importorskip("matplotlib", reason="matplotlib is not installed (the optional extra softrod[render])")

GRAVCOMP = "softrod/GravComp-v1"
LATERAL = "softrod/GravCompLateral-v1"


def obs_slice(env, obs, name):
    s = next(s for s in env.unwrapped.spec_json["observation_slices"] if s["name"] == name)
    return obs[s["start"]: s["start"] + s["len"]]


def test_frames_show_the_state_and_change_with_it(server):
    require_served(server, GRAVCOMP)
    env = gymnasium.make(GRAVCOMP, connect=server.connect, render_mode="rgb_array", baseline=True,
                         observe_markers=True)
    obs, info = env.reset(seed=2)
    first = env.render()
    assert first.dtype == np.uint8 and first.shape == (450, 800, 3)
    # The rendered markers are the ones the server observes (the same f32 values, another output path),
    # and the backbone starts at the base and ends at the last marker (the tip, s = 1).
    np.testing.assert_array_equal(info["render_markers_plant"], obs_slice(env, obs, "markers_plant"))
    np.testing.assert_array_equal(info["render_markers_reference"], obs_slice(env, obs, "markers_reference"))
    bb = info["render_backbone_plant"].reshape(-1, 3)
    assert bb.shape == (render.RENDER_POINTS, 3)
    np.testing.assert_allclose(bb[-1], info["render_markers_plant"].reshape(-1, 3)[-1], atol=1e-6)
    for _ in range(40):
        obs, _, _, _, info = env.step(np.full(env.action_space.shape, -1.0, dtype=np.float32))
    later = env.render()
    assert later.shape == first.shape
    # The plant moved under gravity and full residual: its backbone and the frame differ.
    assert np.max(np.abs(info["render_backbone_plant"].reshape(-1, 3) - bb)) > 1e-3
    assert np.mean(np.any(later != first, axis=-1)) > 0.001
    np.testing.assert_array_equal(info["render_markers_plant"], obs_slice(env, obs, "markers_plant"))
    env.close()


def test_rendering_changes_nothing_the_env_returns(server):
    """Observations, rewards, flags and the released info keys are bit for bit those of a non-rendering env."""
    require_served(server, GRAVCOMP)
    plain = gymnasium.make(GRAVCOMP, connect=server.connect)
    drawn = gymnasium.make(GRAVCOMP, connect=server.connect, render_mode="rgb_array")
    rng = np.random.default_rng(0)
    a, ia = plain.reset(seed=7)
    b, ib = drawn.reset(seed=7)
    for _ in range(30):
        np.testing.assert_array_equal(a, b)
        assert set(ib) - set(ia) == set(render.render_slice_names(drawn.unwrapped.spec_json))
        for k in ia:
            np.testing.assert_array_equal(ia[k], ib[k])
        act = rng.uniform(-1, 1, plain.action_space.shape).astype(np.float32)
        a, ra, ta, tra, ia = plain.step(act)
        b, rb, tb, trb, ib = drawn.step(act)
        assert (ra, ta, tra) == (rb, tb, trb)
    assert plain.unwrapped.spec_json["observation_space"] == drawn.unwrapped.spec_json["observation_space"]
    plain.close()
    drawn.close()


def test_lateral_task_is_drawn_in_3d(server):
    require_served(server, LATERAL)
    env = gymnasium.make(LATERAL, connect=server.connect, render_mode="rgb_array")
    assert env.unwrapped.spec_json["planar"] is False
    env.reset(seed=0)
    first = env.render()
    assert env.unwrapped._renderer.ax.name == "3d"
    for _ in range(20):
        env.step(np.ones(env.action_space.shape, dtype=np.float32))
    assert not np.array_equal(env.render(), first)
    env.close()


def test_record_video_writes_a_video(server, tmp_path):
    require_served(server, GRAVCOMP)
    env = gymnasium.make(GRAVCOMP, connect=server.connect, render_mode="rgb_array", episode_s=0.2)
    steps = env.unwrapped.spec_json["max_episode_steps"]
    push = np.full(env.action_space.shape, -1.0, dtype=np.float32)
    try:
        import imageio_ffmpeg
        import moviepy  # noqa: F401  (RecordVideo writes with it)
    except ImportError:  # no video writer: check the frames RecordVideo would record
        env.reset(seed=0)
        frames = [env.render()]
        for _ in range(steps):
            env.step(push)
            frames.append(env.render())
        assert all(f.shape == (450, 800, 3) for f in frames)
        assert not np.array_equal(frames[0], frames[-1])
        env.close()
        return
    folder = tmp_path / "videos"
    rec = gymnasium.wrappers.RecordVideo(env, str(folder), episode_trigger=lambda k: k == 0,
                                         name_prefix="gravcomp")
    rec.reset(seed=0)
    for k in range(steps):
        _, _, term, trunc, _ = rec.step(push)
        assert not term and trunc == (k == steps - 1)
    rec.close()
    videos = list(folder.glob("*.mp4"))
    assert [v.name for v in videos] == ["gravcomp-episode-0.mp4"], list(folder.iterdir())
    decoded = imageio_ffmpeg.read_frames(str(videos[0]))  # the video read back by ffmpeg
    meta = next(decoded)
    width, height = meta["size"]
    frames = np.array([np.frombuffer(f, dtype=np.uint8).reshape(height, width, 3) for f in decoded])
    assert frames.shape == (steps + 1, 450, 800, 3)  # the reset frame and one per step
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).mean() > 0.05


def test_missing_matplotlib_names_the_extra(server, monkeypatch):
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib now raises ImportError
    with pytest.raises(render.RenderUnavailable, match=r"softrod\[render\]"):
        gymnasium.make(GRAVCOMP, connect=server.connect, render_mode="rgb_array")
    conn = softrod._connection.Connection(server.connect, server.name)
    try:
        assert conn.ping()["batches"] == 0  # refused before anything was made on the server
    finally:
        conn.close()


def test_human_mode_without_a_display_says_so(server, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    with pytest.raises(ValueError, match="needs a display"):
        gymnasium.make(GRAVCOMP, connect=server.connect, render_mode="human")


def test_bad_render_requests_are_refused(server):
    with pytest.raises(ValueError, match="render_mode='ansi' must be None or one of"):
        softrod.SoftrodEnv(GRAVCOMP, connect=server.connect, render_mode="ansi")
    with pytest.raises(ValueError, match="no render outputs"):  # the protocol test task draws nothing
        gymnasium.make(softrod.vector.LINEAR_TEST_ID, connect=server.connect, render_mode="rgb_array")
    with pytest.raises(softrod.ServerError, match="render_points"):
        gymnasium.make(GRAVCOMP, connect=server.connect, render_points=1)
