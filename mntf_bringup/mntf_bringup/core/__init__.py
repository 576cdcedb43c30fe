"""Launcher algorithms: stack definition, command lines, process supervision (no rclpy)."""
