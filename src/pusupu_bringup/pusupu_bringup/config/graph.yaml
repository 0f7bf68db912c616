# Defaults of the orchestrator (pusupu run); every wait is wall-clock time [s].
startup_timeout_s: 90.0     # child processes up, nodes in the graph, lifecycle services ready
connect_timeout_s: 30.0     # every publisher/subscriber pair of the graph visible
settle_s: 1.0               # after the graph is connected: let every DDS reader/writer pair match
transition_timeout_s: 60.0  # one lifecycle transition (configure plans the whole scenario)
command_timeout_s: 5.0      # plant's watchdog: a command not here by then is a fault
stall_margin_s: 5.0         # /clock silent for command_timeout_s + this: the graph is stuck
drain_timeout_s: 15.0       # after the run: until the recorder has every published message
lookahead_steps: 50         # planner's setpoints ahead of /clock
# pmac/dsp ControllerState (controller internals, for plots and `ros2 topic echo`) every
# n-th step: 10 = 100 Hz at 1 kHz. Every number in it is also on a topic recorded at every
# step (reference, measured, output = command) except `saturated`; two messages fewer per
# step cut the graph's CPU by ~15 % (bench/bench_graph.py --state-every 1 vs 10).
# Commands are always published every step. 1 records the internals at every step.
state_every_n_steps: 10
# --realtime: SCHED_FIFO priority of plant, pmac and dsp (every thread of each process;
# 0: none; refused by the OS: a warning and normal priority)
realtime_priority: 50
