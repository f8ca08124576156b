"""sava_ros: the SAVA seat/suspension control design of Mo, Sunwoo & Patten, from paper to bench.

Dependencies run one way: models, road, control -> sim -> bag, analysis -> nodes and cli.
Only ``sava_ros.nodes`` imports rclpy or ROS message packages.
"""

__version__ = "0.1.0"
