"""Fixtures of the reliability tests: a private DDS domain per test and launchers stopped at teardown.

The same pattern as tests/ros/conftest.py (kept separate so this folder can be run on its own): the
``ros_domain`` fixture leases a domain and puts its environment into ``os.environ`` for the test, so
rclpy in this process and every child process inherit it; ``launch`` starts node processes that are
stopped (SIGINT -> SIGTERM -> SIGKILL) however the test ends.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence

import pytest

from sava_ros.graph.domain import DomainLease, allocate_domain
from sava_ros.graph.launcher import Launcher, NodeSpec


@pytest.fixture
def ros_domain(monkeypatch: pytest.MonkeyPatch) -> Iterator[DomainLease]:
    """A private domain for this test (never domain 0)."""
    with allocate_domain() as lease:
        for key, value in lease.env().items():
            if os.environ.get(key) != value:
                monkeypatch.setenv(key, value)
        assert os.environ["ROS_DOMAIN_ID"] not in ("", "0")
        yield lease


@pytest.fixture
def launch(ros_domain: DomainLease) -> Iterator[Callable[..., Launcher]]:
    """``launch(specs, env=..., sink=...)`` starts a Launcher that is stopped at the end of the test."""
    started: list[Launcher] = []

    def start(specs: Sequence[NodeSpec], env: dict[str, str] | None = None,
              sink: Callable[[str], None] | None = None) -> Launcher:
        graph = Launcher(specs, env=env or dict(os.environ), sink=sink or (lambda line: None), sigint_timeout=8.0,
                         tail=200)
        started.append(graph)
        graph.start()
        return graph

    try:
        yield start
    finally:
        for graph in started:
            graph.stop()


@pytest.fixture
def rclpy_context(ros_domain: DomainLease) -> Iterator[object]:
    """An rclpy context of this process in the test's domain, shut down at teardown."""
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain.domain_id)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)
