"""Fixtures of the ROS tests: every test gets its own DDS domain, and none may touch domain 0.

The fixtures are shared with tests/reliability (tests/ros_fixtures.py); here the private domain is
autouse, so even a test that starts no process by hand runs in its own domain. Processes a test starts go
through ``launch`` (stopped at teardown) or ``ros_support.run_helper`` (killed by its timeout).
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from sava_ros.graph.domain import DomainLease
from tests.ros_fixtures import launch, rclpy_context, ros_domain

__all__ = ["launch", "rclpy_context", "ros_domain"]


@pytest.fixture(autouse=True)
def _private_domain(ros_domain: DomainLease) -> Iterator[DomainLease]:
    yield ros_domain
