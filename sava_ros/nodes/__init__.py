"""ROS 2 nodes: thin adapters between the contract's topics and the pure core.

The only package that imports rclpy or message packages; :mod:`sava_ros.nodes.runtime` holds what every
node shares (``run_node``, QoS, dataclass parameters, JointState and clock helpers).
"""
