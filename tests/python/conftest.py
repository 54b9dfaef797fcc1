"""Shared fixtures of the softrod Python end-to-end tests: every test starts its own softrod-server(s)
on free loopback ports (with the protocol test task enabled) and stops them afterwards.

Task ids: each task-level test runs once per id in ``SOFTROD_TEST_TASKS`` (comma-separated; default
``softrod/GravComp-v0,softrod/LinearTest-v0``) and is skipped when the server does not serve that id, so
the suite targets GravComp as soon as the core registry is wired and runs on the test task until then."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import softrod
from softrod._connection import Connection

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "tests" / "fixtures" / "frames"
TASKS = [t for t in os.environ.get("SOFTROD_TEST_TASKS", "softrod/GravComp-v0,softrod/LinearTest-v0").split(",") if t]

# Tests must never fall back to a stray embedded server on the default port.
os.environ.setdefault("SOFTROD_NO_EMBEDDED", "1")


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


@pytest.fixture(params=TASKS)
def task_id(request, server):
    """A task id the ``server`` fixture serves (others are skipped)."""
    if request.param not in served_tasks(server):
        pytest.skip(f"{request.param} is not served by this softrod-server build")
    return request.param
