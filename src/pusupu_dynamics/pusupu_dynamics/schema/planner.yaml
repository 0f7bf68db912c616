# The planner node's parameters (format: pusupu_common/param_schema.py).
node: planner
description: plans the scenario's trajectory and force distribution and streams the setpoints ahead of the plant
parameters:
  scenario_file: shared
  control_rate_hz: shared
  config_dir: shared
  duration_s:
    type: double
    default: 1.0
    unit: s
    description: planned duration, trajectory plus settling [s]
    range: [0.0, 1.0e+6]
    read_only: true
  lookahead_steps:
    type: integer
    default: 50
    unit: steps
    # the upper bound is planner_params.MAX_LOOKAHEAD_STEPS (checked there)
    description: "setpoints published ahead of /clock (at most 4990: twice it, in blocks, must fit the block
      topics' queue of 1000)"
    range: [1, 4990]
  record_block_steps: shared
