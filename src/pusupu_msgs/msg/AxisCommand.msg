# Command from a controller role (pmac or dsp) to the drives, stamped with the
# step of the plant state it was computed from (lockstep, docs/design.md §3.2).

uint8 MODE_SPEED = 0    # speed mode: command is motor speed [rad/s]
uint8 MODE_TORQUE = 1   # torque mode: command is motor torque [N m]
uint8 MODE_DISABLED = 2 # amplifier disabled after a fatal fault: command ignored

std_msgs/Header header  # stamp: t_k of the plant state used
uint64 step             # control step index k
uint8 mode
string[] axis_names     # e.g. axis_1 .. axis_5
float64[] command       # one value per axis, unit by mode
