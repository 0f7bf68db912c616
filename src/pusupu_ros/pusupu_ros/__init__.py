"""The ROS side shared by the pusupu nodes: the lifecycle node base, the lockstep protocol and the controller node shell."""
