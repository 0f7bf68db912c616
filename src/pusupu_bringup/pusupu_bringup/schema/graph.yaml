# The orchestrator's settings (pusupu run), in the nodes' schema format
# (pusupu_common/param_schema.py); every wait is wall-clock time [s]. The node parameters
# it passes (the plant's command_timeout_s, the planner's lookahead_steps, pmac's and dsp's
# state_every_n_steps, ...) take their defaults from the nodes' own schemas, never from
# here; which ones it sets is graph_params.RUN_PARAMS.
node: graph
description: the settings of pusupu run itself (the orchestrator; not a ROS node)
parameters:
  startup_timeout_s:
    type: double
    default: 90.0
    unit: s
    description: child processes up, nodes in the graph, lifecycle services ready [s]
    range: [0.1, 3600.0]
    read_only: true
  connect_timeout_s:
    type: double
    default: 30.0
    unit: s
    description: every publisher/subscriber pair of the graph visible [s]
    range: [0.1, 3600.0]
    read_only: true
  settle_s:
    type: double
    default: 1.0
    unit: s
    description: "after the graph is connected: let every DDS reader/writer pair match [s]"
    range: [0.0, 60.0]
    read_only: true
  transition_timeout_s:
    type: double
    default: 60.0
    unit: s
    description: one lifecycle transition (configure plans the whole scenario) [s]
    range: [0.1, 3600.0]
    read_only: true
  stall_margin_s:
    type: double
    default: 5.0
    unit: s
    description: "no plant progress for command_timeout_s + this (and 4 status periods): stuck [s]"
    range: [0.0, 3600.0]
    read_only: true
  drain_timeout_s:
    type: double
    default: 15.0
    unit: s
    description: "after the run: until the recorder has every published message [s]"
    range: [0.0, 3600.0]
    read_only: true
  # Refused by the OS (no CAP_SYS_NICE, RLIMIT_RTPRIO 0): a warning, normal priority.
  # Real time: the servo loop meets its deadlines on a busy machine (docs/design.md §3.6).
  realtime_chain_priority:
    type: integer
    default: 50
    description: "SCHED_FIFO priority of the critical chain (plant, pmac, dsp; every thread of each process)
      in real time (--realtime); pusupu run --chain-priority P sets it for the run; 0: normal scheduling"
    range: [0, 99]
    read_only: true
  # Lockstep: normal. The chain is runnable nearly all the time there, so under SCHED_FIFO it
  # kept both cores of a 2-core machine busy and starved everything at normal priority,
  # the ros2 command line and the user's desktop included (docs/design.md §3.6).
  lockstep_chain_priority:
    type: integer
    default: 0
    description: "SCHED_FIFO priority of the critical chain in lockstep; --chain-priority P sets it for the
      run; 0: normal scheduling"
    range: [0, 99]
    read_only: true
  lock_parameters:
    type: bool
    default: false
    description: "refuse every run-time parameter change (ros2 param set, another process on the domain) with
      a reason naming this option (pusupu run --lock-parameters). Off: changes are taken, and the run says so
      (summary parameters_changed_during_run, exit code 3)"
    read_only: true
