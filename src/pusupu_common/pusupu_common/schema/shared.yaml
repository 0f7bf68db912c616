# Parameters several nodes declare, defined once; a node's schema names them
# (``control_rate_hz: shared``) or a group of them (``controller_role: shared``).
# Format: pusupu_common/param_schema.py.
description: parameters several nodes share
parameters:
  control_rate_hz:
    type: double
    default: 1000.0
    unit: Hz
    description: lockstep control rate [Hz]
    range: [10.0, 20000.0]          # pusupu_common.timebase.CONTROL_RATE_RANGE_HZ
    read_only: true
  scenario_file:
    type: string
    default: ""
    description: scenario YAML (validated by the orchestrator; in a graph run the copy in the run folder)
    read_only: true
  config_dir:
    type: string
    default: ""
    description: "directory with copies of the packages' configuration YAMLs (<dir>/<package>/<file>), read
      instead of the installed ones; empty: the installed ones"
    read_only: true
  state_every_n_steps:
    type: integer
    default: 10
    unit: steps
    description: "publish the ControllerState topic every n-th step (10: 100 Hz at 1 kHz; 1: every step;
      commands are always published every step)"
    range: [1, 1000000]
    read_only: true
  record_block_steps:
    type: integer
    default: 50
    unit: steps
    description: "steps per block: the node hands the recorder the messages it published in blocks of this
      many steps (the planner also sends its setpoints in such blocks)"
    range: [10, 100000]             # from pusupu_common.params.MIN_BLOCK_STEPS
    read_only: true
  realtime_priority:
    type: integer
    default: 0
    description: "SCHED_FIFO priority of every thread of the process (0: none; pusupu run sets it for plant,
      pmac and dsp from --chain-priority; refused by the OS: a warning, the run goes on)"
    range: [0, 99]
    read_only: true
groups:
  # the settings both controller roles (pmac, dsp) have, beside their own
  controller_role: [control_rate_hz, state_every_n_steps, config_dir, record_block_steps, realtime_priority]
