"""6PUS-UPU kinematics, Kane inverse dynamics, force distribution, trajectories, and the planner node."""
