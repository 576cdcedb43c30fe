"""Pure algorithms shared by every mntf package (no rclpy, no message imports)."""
