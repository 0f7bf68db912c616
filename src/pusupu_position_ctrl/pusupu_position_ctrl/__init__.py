"""PMAC role: three-loop and 2-DOF IMC position control of axes 1-5, and the pmac node."""
