"""Bad input raises a clear exception in the client, and the server keeps serving everyone else."""

import numpy as np
import pytest

import softrod
from softrod import ServerError, _frames
from softrod._connection import Connection


@pytest.fixture
def venv(server, task_id):
    v = softrod.make_vec(task_id, num_envs=2, connect=server.connect)
    v.reset(seed=0)
    yield v
    v.close()


def zeros(v):
    return np.zeros(v.action_space.shape, dtype=np.float32)


def test_nan_action_is_a_server_error_naming_the_env(venv):
    a = zeros(venv)
    a[1, 0] = np.nan
    with pytest.raises(ServerError) as e:
        venv.step(a)
    assert e.value.code == "invalid_request" and "env 1" in e.value.message
    venv.step(zeros(venv))  # the batch still steps


def test_wrong_shape_and_dtype_rejected_by_client(venv):
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((3, *venv.single_action_space.shape), dtype=np.float32))
    with pytest.raises(TypeError, match="dtype"):
        venv.step(np.zeros(venv.action_space.shape, dtype=np.int64))


def test_unknown_handle_and_bad_frame(server, venv):
    conn = Connection(server.connect, server.name)
    try:
        k = venv.single_action_space.shape[0]
        with pytest.raises(ServerError) as e:
            conn.call("step", _frames.encode_step(0xFEEDFACECAFEBEEF, np.zeros((2, k), np.float32)))
        assert e.value.code == "unknown_handle"
        with pytest.raises(ServerError) as e:
            conn.call("step", b"SRFR-not-a-frame")
        assert e.value.code == "bad_frame" and "too short" in e.value.message
        with pytest.raises(ServerError) as e:
            conn.call("make", b"{oops")
        assert e.value.code == "bad_request"
    finally:
        conn.close()
    venv.step(zeros(venv))


def test_unknown_task_and_invalid_config(server, task_id):
    with pytest.raises(ServerError) as e:
        softrod.make_vec("softrod/NoSuchTask-v0", num_envs=1, connect=server.connect)
    assert e.value.code == "unknown_task" and "NoSuchTask" in e.value.message
    with pytest.raises(ServerError) as e:
        softrod.make_vec(task_id, num_envs=1, connect=server.connect, no_such_option=1)
    assert e.value.code == "invalid_config" and "no_such_option" in e.value.message


def test_make_flood_beyond_limits_refused_others_keep_serving(make_server, task_id):
    srv = make_server(max_batches=4, max_envs_per_batch=16)
    keep = [softrod.make_vec(task_id, num_envs=2, connect=srv.connect) for _ in range(4)]
    for _ in range(10):
        with pytest.raises(ServerError) as e:
            softrod.make_vec(task_id, num_envs=1, connect=srv.connect)
        assert e.value.code == "limit_exceeded" and "--max-batches" in e.value.message
    keep[0].close()
    with pytest.raises(ServerError) as e:
        softrod.make_vec(task_id, num_envs=17, connect=srv.connect)
    assert e.value.code == "limit_exceeded" and "--max-envs-per-batch" in e.value.message
    for v in keep[1:]:
        v.reset(seed=1)
        v.step(zeros(v))
        v.close()


def test_no_server_without_embedded_is_unavailable():
    from softrod.server import free_loopback_endpoint
    with pytest.raises(softrod.ServerUnavailable):
        softrod.make_vec("softrod/LinearTest-v0", num_envs=1, connect=free_loopback_endpoint(), embedded=False)


def require_gravcomp(srv):
    """The server must serve GravComp-v0: a registry that lost it fails these tests, it does not skip them."""
    conn = Connection(srv.connect, srv.name)
    try:
        served = [t["id"] for t in conn.call_json("tasks")["tasks"]]
    finally:
        conn.close()
    assert "softrod/GravComp-v0" in served, f"softrod/GravComp-v0 is not served (served: {served})"


def test_out_of_range_config_fields_refused_at_make(server):
    """substeps = 4e9 used to be accepted (its first step then stalled the server)."""
    require_gravcomp(server)
    for field, value in [("substeps", 4_000_000_000), ("control_period_s", 1e-9), ("episode_s", 1e12),
                         ("integrator", {"newton_iterations": 1_000_000})]:
        with pytest.raises(ServerError) as e:
            softrod.make_vec("softrod/GravComp-v0", num_envs=1, connect=server.connect, **{field: value})
        assert e.value.code == "invalid_config", (field, e.value)
        assert (field if field != "integrator" else "newton_iterations") in e.value.message


def test_step_work_above_the_server_limit_refused(make_server):
    srv = make_server(extra_args=["--max-step-work", "3000"])
    require_gravcomp(srv)
    with pytest.raises(ServerError) as e:
        softrod.make_vec("softrod/GravComp-v0", num_envs=4, connect=srv.connect, substeps=1000)
    assert e.value.code == "limit_exceeded" and "--max-step-work" in e.value.message
    v = softrod.make_vec("softrod/GravComp-v0", num_envs=1000, connect=srv.connect)  # 1000 × 3 × 1
    v.close()


def test_huge_reset_options_refused_at_once(make_server):
    """4 MB of junk options on a 4096-env batch was refused only after 42 s (cloned per env first)."""
    import time
    srv = make_server(max_envs_per_batch=4096)
    require_gravcomp(srv)
    v = softrod.make_vec("softrod/GravComp-v0", num_envs=4096, connect=srv.connect)
    try:
        t0 = time.monotonic()
        with pytest.raises(ServerError) as e:
            v.reset(options={"junk": "A" * 4_000_000})
        took = time.monotonic() - t0
        assert e.value.code == "invalid_request" and "junk" in e.value.message
        assert took < 10.0, f"refused after {took:.1f} s"
        with pytest.raises(ServerError) as e:
            v.reset(options={"junk": "A" * 9_000_000})
        assert e.value.code == "limit_exceeded" and "--max-request-bytes" in e.value.message
        v.reset(seed=0)
        v.step(np.zeros(v.action_space.shape, dtype=np.float32))
    finally:
        v.close()


def test_nonfinite_reason_reaches_the_client(server):
    """An exploding env (a 50 kN reference pull) is truncated with info nonfinite = 1 and its reason."""
    require_gravcomp(server)
    v = softrod.make_vec("softrod/GravComp-v0", num_envs=2, connect=server.connect, tension_max_n=1e5)
    try:
        calm = {"reference": {"type": "step", "time_s": 0.0, "tensions_n": [2.0]}}
        wild = {"reference": {"type": "step", "time_s": 0.0, "tensions_n": [5e4]}}
        v.reset(seed=[1, 2], options=[calm, wild])
        for _ in range(50):
            _, _, _, trunc, info = v.step(np.zeros(v.action_space.shape, dtype=np.float32))
            if info["nonfinite"][1] == 1.0:
                assert trunc[1]
                assert list(info["_failure"]) == [False, True]
                assert info["failure_code"][1] == "nonfinite"
                assert "at t = " in info["failure"][1], info["failure"][1]
                break
        else:
            raise AssertionError("the wild env never failed")
    finally:
        v.close()
