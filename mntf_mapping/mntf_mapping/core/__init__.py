"""Mapping algorithms (no rclpy, no message imports)."""
