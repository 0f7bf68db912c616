"""Shared, ROS-free helpers of pusupu: input validation and strict YAML loading."""
