"""What ``sava topic``, ``sava node`` and ``sava monitor`` compute, without ROS: decoding raw CDR by type
name, ros2-style echo text and CSV rows, ``ros2 topic hz`` statistics, the monitor's table.

The ROS side (``sava_ros.nodes.introspect``) only takes serialized messages with their middleware times
and hands them here, so every number these tools print is testable without a DDS participant.
"""
