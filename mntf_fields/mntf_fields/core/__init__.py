"""Neural time field algorithms (pure PyTorch + numpy; no rclpy, no message imports)."""
