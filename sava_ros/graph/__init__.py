"""Running a node graph from plain Python: DDS domain isolation and process supervision (no rclpy)."""
