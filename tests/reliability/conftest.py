"""Fixtures of the reliability tests: a private DDS domain per test, launchers stopped at teardown, an
rclpy context in the test's domain (shared with tests/ros, see tests/ros_fixtures.py)."""

from tests.ros_fixtures import launch, rclpy_context, ros_domain

__all__ = ["launch", "rclpy_context", "ros_domain"]
