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
