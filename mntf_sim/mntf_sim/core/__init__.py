"""Simulation algorithms (no rclpy, no message imports)."""
