"""Fixtures shared by the test folders that start DDS participants (tests/ros, tests/reliability).

``ros_domain`` leases a private domain (``sava_ros.graph.domain``) and puts its environment into
``os.environ`` for the test's lifetime, so both rclpy in this process and every child process inherit it;
the guard fails the test if anything left it on domain 0 or changed it. ``launch`` starts node processes
that are stopped (SIGINT -> SIGTERM -> SIGKILL) however the test ends; ``rclpy_context`` is an rclpy
context of this process in the test's domain. Import them into a folder's conftest.py.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence

import pytest

from sava_ros.graph.domain import DomainLease, allocate_domain
from sava_ros.graph.launcher import Launcher, NodeSpec


@pytest.fixture
def ros_domain(monkeypatch: pytest.MonkeyPatch) -> Iterator[DomainLease]:
    """A private domain for this test; the guard fails the test if anything left it on domain 0."""
    with allocate_domain() as lease:
        for key, value in lease.env().items():
            if os.environ.get(key) != value:
                monkeypatch.setenv(key, value)
        for key in set(os.environ) - set(lease.env()):
            monkeypatch.delenv(key)
        assert os.environ["ROS_DOMAIN_ID"] not in ("", "0")
        yield lease
        assert os.environ.get("ROS_DOMAIN_ID") == str(lease.domain_id), "a test changed its ROS domain"


@pytest.fixture
def launch(ros_domain: DomainLease) -> Iterator[Callable[..., Launcher]]:
    """``launch(specs, env=..., sink=...)`` starts a Launcher that is stopped at the end of the test."""
    started: list[Launcher] = []

    def start(
        specs: Sequence[NodeSpec], env: dict[str, str] | None = None, sink: Callable[[str], None] | None = None
    ) -> Launcher:
        graph = Launcher(
            specs, env=env or dict(os.environ), sink=sink or (lambda line: None), sigint_timeout=8.0, tail=200
        )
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
