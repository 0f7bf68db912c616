"""Plant simulator: servo drives, ball screws, branch compliance, the 6PUS-UPU mechanism, sensors, and the plant node that owns /clock."""
