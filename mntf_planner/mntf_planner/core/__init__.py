"""Planning algorithms (no rclpy, no message imports)."""
