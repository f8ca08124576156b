"""sava_ros: the SAVA seat/suspension control design of Mo, Sunwoo & Patten, from paper to bench.

Dependencies run one way (``tests/test_architecture.py`` holds the table and enforces it):
errors, timebase -> models, realtime -> road, plant, bag -> contract -> control, estimation -> safety -> sim,
hardware -> runconfig, analysis -> studies -> graph -> nodes -> cli. Only ``sava_ros.nodes`` imports rclpy or ROS
message packages.
"""

__version__ = "0.1.0"
