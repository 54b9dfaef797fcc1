"""Several servers behind one Zenoh router (docs/protocol.md, "Several servers behind a router"): a
``softrod-server --route-only`` router, two servers that connect to it as Zenoh clients (each with its own
``--name``, listening nowhere), and a client that connects only to the router, finds both servers there and
shards one vector env of 64 over them, bit-identical to the same 64 envs on one server."""

import json
import time

import numpy as np
import pytest
import zenoh

import softrod
from softrod.errors import ServerUnavailable

NUM_ENVS = 64


def trace(task_id, seed, steps=20, **make_kwargs):
    """Observations, rewards and flags of a seeded run with fixed random actions."""
    venv = softrod.make_vec(task_id, num_envs=NUM_ENVS, **make_kwargs)
    rng = np.random.default_rng(99)
    obs, _ = venv.reset(seed=seed)
    out = [obs.copy()]
    for _ in range(steps):
        obs, rew, term, trunc, _ = venv.step(rng.uniform(-1, 1, size=venv.action_space.shape).astype(np.float32))
        out += [obs.copy(), rew.copy(), term.copy(), trunc.copy()]
    venv.close()
    return out


@pytest.fixture
def router():
    with softrod.serve_router() as r:
        yield r


def test_two_servers_behind_a_router_shard_one_vector_env(router, make_server, server, task_id):
    workers = [make_server(name=n, router=router.connect) for n in ("worker-b", "worker-a")]
    assert all(w.listen is None and w.connect == router.connect for w in workers)
    names = softrod.discover_servers(router.connect)
    assert names == ["worker-a", "worker-b"]

    venv = softrod.make_vec(task_id, num_envs=NUM_ENVS, connect=router.connect, name=names)
    stats = venv.server_info()
    assert [(s["server"], s["envs"], s["batches"]) for s in stats] == [("worker-a", 32, 1), ("worker-b", 32, 1)]
    venv.close()

    sharded = trace(task_id, seed=5, connect=router.connect, name=names)
    single = trace(task_id, seed=5, connect=server.connect)
    assert len(sharded) == len(single)
    assert all(np.array_equal(x, y) for x, y in zip(sharded, single))
    # Each worker stepped its own half: 20 steps of 32 envs in that run (and none in the other's name).
    probe = softrod.make_vec(task_id, num_envs=2, connect=router.connect, name=names)
    served = {s["server"]: s["env_steps_served"] for s in probe.server_info()}
    probe.close()
    assert served == {"worker-a": 32 * 20, "worker-b": 32 * 20}


def test_discovery_through_an_empty_router_names_the_address(router):
    with pytest.raises(ServerUnavailable, match=router.connect.replace(".", r"\.")):
        softrod.discover_servers(router.connect, timeout_s=1.0)


def test_a_server_joins_a_running_router_and_leaves_it(router, make_server):
    a = make_server(name="first", router=router.connect)
    assert softrod.discover_servers(router.connect) == ["first"]
    b = make_server(name="second", router=router.connect)
    assert softrod.discover_servers(router.connect) == ["first", "second"]
    a.stop()
    assert softrod.discover_servers(router.connect) == ["second"]
    b.stop()


def test_router_and_listen_are_exclusive(router):
    with pytest.raises(ValueError, match="router="):
        softrod.serve(name="x", listen="tcp/127.0.0.1:1", router=router.connect)


def test_an_old_server_behind_the_router_is_refused_naming_both_protocols(router, make_server):
    """A server of protocol 0 (its ``info`` is all it speaks here) joins the router beside a current one."""
    make_server(name="current", router=router.connect)
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([router.connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    old_info = json.dumps({"protocol": 0, "server": "old", "version": "0.0.1"})
    with zenoh.open(conf) as session:
        q = session.declare_queryable("softrod/v1/old/info", lambda query: query.reply(query.key_expr, old_info))
        # The declaration reaches the router asynchronously: until then discovery finds only "current".
        deadline = time.monotonic() + 10
        with pytest.raises(softrod.ProtocolMismatch, match="'old'.*protocol 0.*protocol 1"):
            while time.monotonic() < deadline:
                assert softrod.discover_servers(router.connect) == ["current"]
                time.sleep(0.05)
        with pytest.raises(softrod.ProtocolMismatch, match="'old'.*protocol 0.*protocol 1"):
            softrod.make_vec("softrod/LinearTest-v0", 4, connect=router.connect, name="old")
        q.undeclare()
