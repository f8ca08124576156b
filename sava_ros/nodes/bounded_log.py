"""The logger every sava node logs through: each line bounded in length, whatever it quotes.

A log line may quote what arrived (a joint name, a rejected command's reason, a topic name): traffic a
hostile or broken peer controls. A 1 MB name logged once a second costs the loop, so every line is cut to
:data:`MAX_LOG_CHARS` (with a count of what was cut), and line breaks in it are escaped, in one place
instead of at each call.
"""

from __future__ import annotations

import os
from typing import Any

from rclpy.impl import rcutils_logger
from rclpy.impl.rcutils_logger import RcutilsLogger

from sava_ros.files import LINE_LIMIT, one_line

#: Longest log line a node emits [characters].
MAX_LOG_CHARS = LINE_LIMIT

# rclpy finds the call site of a log call (for throttle_duration_sec and once) by skipping the frames of
# its own logging modules; this module is one more of them, so each call site keeps its own throttle.
rcutils_logger._internal_callers.append(os.path.realpath(__file__))


class BoundedLogger(RcutilsLogger):
    """An rcutils logger whose messages are one line (breaks escaped: a name cannot forge a log line) of
    at most :data:`MAX_LOG_CHARS`."""

    def log(self, message: Any, severity: Any, **kwargs: Any) -> bool:
        return bool(super().log(one_line(str(message), MAX_LOG_CHARS), severity, **kwargs))
