"""Shared fixtures of the softrod Python end-to-end tests: every test starts its own softrod-server(s)
on free loopback ports (with the protocol test task enabled) and stops them afterwards.

Task ids: each task-level test runs once per id in ``SOFTROD_TEST_TASKS`` (comma-separated; default
``softrod/GravComp-v0,softrod/LinearTest-v0``: the thesis task of the core registry and the protocol test
task). An id the server does not serve fails the test, naming the ids it does serve: a task missing from
the registry is a broken build, not something to skip."""

from __future__ import annotations

import os
from pathlib import Path

import gymnasium
import pytest

import softrod
from softrod._connection import Connection

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "tests" / "fixtures" / "frames"
TASKS = [t for t in os.environ.get("SOFTROD_TEST_TASKS", "softrod/GravComp-v0,softrod/LinearTest-v0").split(",") if t]

#: The protocol test task (softrod-server --test-task, a build with the `test-task` feature): not in the
#: package's public registry, so the tests register it with gymnasium themselves.
LINEAR_TEST_ID = "softrod/LinearTest-v0"
if LINEAR_TEST_ID not in gymnasium.registry:
    gymnasium.register(id=LINEAR_TEST_ID, entry_point="softrod.env:SoftrodEnv", kwargs={"task_id": LINEAR_TEST_ID})

# Tests must never fall back to a stray embedded server on the default port.
os.environ.setdefault("SOFTROD_NO_EMBEDDED", "1")


def pytest_configure(config):
    config.addinivalue_line("markers", "wheel: builds the softrod wheel with maturin (cargo, incremental) and "
                                       "installs it in a fresh venv; a few minutes (`-m 'not wheel'` skips it)")


def start_server(**kwargs) -> softrod.LocalServer:
    kwargs.setdefault("test_task", True)
    kwargs.setdefault("threads", 2)
    return softrod.serve(**kwargs)


@pytest.fixture
def server():
    srv = start_server()
    yield srv
    srv.stop()


@pytest.fixture
def make_server():
    """A factory of servers (keyword arguments of softrod.LocalServer), all stopped at the end."""
    started = []

    def make(**kwargs):
        srv = start_server(**kwargs)
        started.append(srv)
        return srv

    yield make
    for s in started:
        s.stop()


def served_tasks(srv) -> list[str]:
    conn = Connection(srv.connect, srv.name)
    try:
        return [t["id"] for t in conn.call_json("tasks")["tasks"]]
    finally:
        conn.close()


def require_served(srv, task: str) -> str:
    """``task``, failing the test when ``srv`` does not serve it."""
    served = served_tasks(srv)
    if task not in served:
        pytest.fail(f"{task} is not served by this softrod-server build (it serves: {', '.join(served)})",
                    pytrace=False)
    return task


@pytest.fixture(params=TASKS)
def task_id(request, server):
    """A task id of ``SOFTROD_TEST_TASKS``, which the ``server`` fixture must serve."""
    return require_served(server, request.param)
