"""Pure building blocks of a fixed-rate loop (no ROS): statistics, and (sava_ros.realtime.*) what the node
runtime stands on."""
