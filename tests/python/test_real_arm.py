"""``softrod-real serve --emulate --camera synthetic``: the real-arm server on the emulated XM430 bus with the
digital twin filmed by the synthetic camera. The Python client runs the pure feedforward policy (zero residual)
through the same API as the simulated task; the camera-tracked markers follow the model's markers, and the
spaces equal the simulated task's."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import softrod
from softrod._connection import Connection
from softrod.errors import ServerUnavailable
from softrod.server import free_loopback_endpoint

REAL_TASK = "softrod/RealArm-v0"
SIM_TASK = "softrod/GravComp-v0"
BINARY = "softrod-real"
STARTUP_TIMEOUT_S = 30.0
#: A short episode with the markers observed; a constant 1 N reference from t = 0 (bends the rod by centimetres).
CONFIG = {"episode_s": 1.5, "observe_markers": True, "hardware": {"camera": {"every_steps": 25}, "max_current_a": 2.0}}
REFERENCE = {"reference": {"type": "step", "time_s": 0.0, "tensions_n": [1.0]}}
#: Tracked vs model marker distance (mm): tracker ≤ 0.6 mm at 0.5 m with σ = 2 noise (docs/hardware.md) plus the
#: motors' profile-limited lag (60 rev/min, 10 rev/s²) behind a model whose tendons move ~1 mm per step.
FOLLOW_TOL_MM = 6.0
#: Largest single-frame distance per marker (mm): a frame in the middle of a fast swing.
FOLLOW_MAX_MM = 15.0

#: The emulated Present Current is a stand-in spring, not a tension model: the operator's ceiling is 2 A (a client
#: may only tighten what ``serve`` was started with).
MAX_CURRENT_A = "2.0"


def find_real_binary() -> str:
    for c in (os.environ.get("SOFTROD_REAL"), shutil.which(BINARY),
              os.environ.get("SOFTROD_TARGET_DIR") and str(Path(os.environ["SOFTROD_TARGET_DIR"]) / BINARY),
              str(Path(__file__).resolve().parents[2] / "target" / "release" / BINARY)):
        if c and os.access(c, os.X_OK):
            return c
    pytest.skip(f"{BINARY} is not built (set SOFTROD_TARGET_DIR or SOFTROD_REAL)")


@pytest.fixture
def real_server():
    listen = free_loopback_endpoint()
    name = "realtest"
    args = [find_real_binary(), "serve", "--listen", listen, "--name", name, "--emulate", "--camera", "synthetic",
            "--enable-torque", "--max-current-a", MAX_CURRENT_A]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    try:
        while True:
            if proc.poll() is not None:
                raise RuntimeError(f"softrod-real serve exited {proc.returncode}: {proc.stderr.read().decode()}")
            try:
                conn = Connection(listen, name, timeout_s=2.0)
                try:
                    conn.ping()
                    break
                finally:
                    conn.close()
            except ServerUnavailable:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.05)
        yield listen, name
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    assert proc.returncode == 0, f"softrod-real serve exited {proc.returncode}"


def info_slice(spec: dict, name: str) -> slice:
    s = next(s for s in spec["info_slices"] if s["name"] == name)
    return slice(s["start"], s["start"] + s["len"])


def test_spaces_equal_the_simulated_task(real_server, server):
    listen, name = real_server
    real = softrod.make_vec(REAL_TASK, connect=listen, name=name, **CONFIG)
    sim_config = {k: v for k, v in CONFIG.items() if k != "hardware"}
    sim = softrod.make_vec(SIM_TASK, connect=server.connect, **sim_config)
    try:
        assert real.single_observation_space == sim.single_observation_space
        assert real.single_action_space == sim.single_action_space
        assert real.spec_json["observation_slices"] == sim.spec_json["observation_slices"]
        n = len(sim.spec_json["info_slices"])
        assert real.spec_json["info_slices"][:n] == sim.spec_json["info_slices"]
    finally:
        real.close()
        sim.close()


def test_feedforward_policy_tracked_markers_follow_the_model(real_server):
    listen, name = real_server
    env = gymnasium.make(REAL_TASK, connect=listen, name=name, timeout_s=30.0, **CONFIG)
    spec = env.unwrapped.spec_json
    obs, info = env.reset(seed=0, options=REFERENCE)
    assert env.observation_space.contains(obs)
    assert info["real_tracking_status"] == 0
    assert np.all(info["real_markers_seen"] == 1)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)  # the pure feedforward policy
    errors = []
    truncated = False
    steps = 0
    while not truncated:
        obs, reward, terminated, truncated, info = env.step(zero)
        steps += 1
        if info["real_tracking_age_steps"] == 0:
            errors.append(info["real_tracking_error_mm"])
    assert steps == spec["max_episode_steps"]
    # The rod bent: the goal tendon lengths moved by more than a millimetre, and the encoders followed (a profile-limited
    # motor lag behind goals moving ~1 mm per step: within 5 mm).
    assert np.max(np.abs(info["real_tendon_length_goal_m"])) > 1e-3
    np.testing.assert_allclose(info["real_tendon_length_encoder_m"], info["real_tendon_length_goal_m"], atol=5e-3)
    assert np.all(info["real_markers_seen"] == 1)
    # The tracked markers (model frame) are where the model's plant markers are (obs "markers_plant").
    plant = obs[next(slice(s["start"], s["start"] + s["len"]) for s in spec["observation_slices"]
                     if s["name"] == "markers_plant")].reshape(4, 3)
    tracked = np.asarray(info["real_markers_tracked"]).reshape(4, 3)
    dist_mm = np.linalg.norm(tracked - plant, axis=1) * 1e3
    assert np.all(dist_mm < FOLLOW_MAX_MM), dist_mm
    # The first frames are in the transient from the straight start (not a static equilibrium of the rod).
    assert np.median(errors[2:]) < FOLLOW_TOL_MM, errors
    assert max(errors[2:]) < FOLLOW_MAX_MM, errors
    env.close()


def test_real_arm_is_registered_with_gymnasium():
    assert REAL_TASK in gymnasium.registry
    assert REAL_TASK in softrod.REAL_TASK_IDS


def test_a_client_cannot_widen_the_operator_limits(real_server):
    """The operator's flags are the ceiling: more current, more travel, the motors' watchdog off or another port
    are refused with invalid_config naming the field and the operator's value."""
    listen, name = real_server
    for field, value, operator in [("max_current_a", 100, "2"), ("max_travel_ticks", 2_000_000_000, "8192"),
                                   ("motor_watchdog_ms", 0, "1000"), ("port", "/dev/ttyUSB1", "null")]:
        with pytest.raises(softrod.ServerError) as e:
            softrod.make_vec(REAL_TASK, connect=listen, name=name, hardware={field: value})
        assert e.value.code == "invalid_config", e.value
        assert f"hardware.{field}" in str(e.value) and f"operator's value is {operator}" in str(e.value), e.value
