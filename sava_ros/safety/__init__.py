"""The command safety layer shared by the plant node and the valve driver (pure, no ROS)."""

from sava_ros.safety.guard import CommandGuard, GuardState, GuardStatus

__all__ = ["CommandGuard", "GuardState", "GuardStatus"]
