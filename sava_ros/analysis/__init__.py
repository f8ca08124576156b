"""Analysis: comfort metrics (ISO 2631-1), spectral estimates and reductions; pure, no ROS."""
