"""Simulation on top of the plant's stepping function: the offline loop (``simulate``), its result object,
and the plant/controller node logic without ROS (``loops``)."""
