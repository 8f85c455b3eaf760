"""Bag I/O on ``rosbags`` (no rclpy): writing raw CDR messages, reading topics into numpy."""
