"""Seeds are honoured across connections (envpool's test): the same seed over two separate connections
gives bit-identical runs, a different seed a different one."""

import numpy as np

import softrod


def rollout(address, task_id, seed, steps=50, num_envs=4):
    venv = softrod.make_vec(task_id, num_envs=num_envs, connect=address)
    rng = np.random.default_rng(1234)  # the same actions for every run
    obs, _ = venv.reset(seed=seed)
    trace = [obs.copy()]
    for _ in range(steps):
        a = rng.uniform(-1, 1, size=venv.action_space.shape).astype(np.float32)
        obs, rew, term, trunc, _ = venv.step(a)
        trace += [obs.copy(), rew.copy(), term.copy(), trunc.copy()]
    venv.close()
    return trace


def test_same_seed_same_run_different_seed_different_run(server, task_id):
    a = rollout(server.connect, task_id, seed=7)
    b = rollout(server.connect, task_id, seed=7)
    c = rollout(server.connect, task_id, seed=8)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    # envpool's rule: a different seed must eventually differ (GravComp starts every episode straight and at
    # rest, so its reset observation is the same for every seed; the seeded reference shows up later).
    assert any(not np.array_equal(x, y) for x, y in zip(a, c))


def test_make_seed_equals_reset_seed(server, task_id):
    v1 = softrod.make_vec(task_id, num_envs=2, connect=server.connect, seed=11)
    v2 = softrod.make_vec(task_id, num_envs=2, connect=server.connect)
    o1, _ = v1.reset()
    o2, _ = v2.reset(seed=11)
    np.testing.assert_array_equal(o1, o2)
    v1.close()
    v2.close()
