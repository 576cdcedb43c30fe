"""Exploration algorithms (no rclpy, no message imports)."""
