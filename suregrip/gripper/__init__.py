"""Gripper model and the gripper-to-surface fit (pure: arrays in, values out)."""
