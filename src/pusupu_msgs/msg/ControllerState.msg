# Controller internals worth plotting: one sample every state_every_n_steps-th control
# step (the controller nodes' parameter; 10 by default, i.e. 100 Hz at 1 kHz).

std_msgs/Header header
uint64 step
string controller       # e.g. three_loop, imc, pi, fuzzy_pid, fofpid
string[] axis_names
float64[] reference     # per axis, SI (m for position axes, N for the force axis)
float64[] measured      # per axis, SI
float64[] error         # reference - measured
float64[] output        # command sent, rad/s or N m
bool saturated
