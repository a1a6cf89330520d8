"""Conversions between drill_sim model values and ROS 2 messages (no node here)."""
