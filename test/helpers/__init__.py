"""Helpers of the test suite (process control, an in-test rclpy node)."""
