"""One vector env sharded over two servers steps exactly like the same batch on one server (env i gets
seed base + i wherever it lives), and each server holds its share."""

import numpy as np

import softrod
from test_determinism import rollout


def test_two_servers_shard_one_vector_env(make_server, task_id):
    a, b = make_server(), make_server()
    venv = softrod.make_vec(task_id, num_envs=5, connect=[a.connect, b.connect])
    stats = venv.server_info()
    assert [s["envs"] for s in stats] == [3, 2]
    venv.close()
    sharded = rollout([a.connect, b.connect], task_id, seed=3, num_envs=5)
    single = rollout(a.connect, task_id, seed=3, num_envs=5)
    assert all(np.array_equal(x, y) for x, y in zip(sharded, single))


def test_shards_by_server_name(make_server, task_id):
    a = make_server(name="left")
    venv = softrod.make_vec(task_id, num_envs=4, connect=a.connect, name="left")
    assert venv.server_info()[0]["server"] == "left"
    venv.close()
