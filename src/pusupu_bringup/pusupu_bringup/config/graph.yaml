# Defaults of the orchestrator (pusupu run); every wait is wall-clock time [s].
# The node parameters it passes (the plant's command_timeout_s, the planner's
# lookahead_steps, pmac's and dsp's state_every_n_steps) take their defaults from the
# nodes' own parameter schemas (<package>/<node>_params.py), never from here.
startup_timeout_s: 90.0     # child processes up, nodes in the graph, lifecycle services ready
connect_timeout_s: 30.0     # every publisher/subscriber pair of the graph visible
settle_s: 1.0               # after the graph is connected: let every DDS reader/writer pair match
transition_timeout_s: 60.0  # one lifecycle transition (configure plans the whole scenario)
stall_margin_s: 5.0         # no plant progress for command_timeout_s + this (and 4 status periods): stuck
drain_timeout_s: 15.0       # after the run: until the recorder has every published message
# SCHED_FIFO priority of the critical chain, plant, pmac and dsp (every thread of each
# process), per mode; pusupu run --chain-priority P sets it for the run's mode; 0: normal
# scheduling. Refused by the OS (no CAP_SYS_NICE, RLIMIT_RTPRIO 0): a warning, normal priority.
# Real time: the servo loop meets its deadlines on a busy machine (docs/design.md §3.6).
realtime_chain_priority: 50
# Lockstep: normal. The chain is runnable nearly all the time there, so under SCHED_FIFO it
# kept both cores of a 2-core machine busy and starved everything at normal priority,
# the ros2 command line and the user's desktop included (docs/design.md §3.6).
lockstep_chain_priority: 0
# Refuse every run-time parameter change (ros2 param set, another process on the domain)
# with a reason naming this option (pusupu run --lock-parameters). Off: changes are taken,
# and the run says so (summary parameters_changed_during_run, exit code 3).
lock_parameters: false
