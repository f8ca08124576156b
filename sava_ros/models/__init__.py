"""Equations of motion, SAVA hydraulics and parameters (pure numpy, no ROS)."""
