"""The in-process simulation: the lockstep engine over the node roles, pusupu simulate, the single-axis runs and Dou's example (no ROS imports)."""
