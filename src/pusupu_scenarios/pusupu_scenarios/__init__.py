"""Scenarios: the shipped scenario files and the code that reads and checks them (no ROS imports)."""
