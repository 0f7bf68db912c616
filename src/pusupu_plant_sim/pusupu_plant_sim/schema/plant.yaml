# The plant node's parameters (format: pusupu_common/param_schema.py).
node: plant
description: simulates the mechanism, the six drives and the sensors, and steps the lockstep
parameters:
  scenario_file: shared
  control_rate_hz: shared
  config_dir: shared
  n_steps:
    type: integer
    default: 1
    unit: steps
    description: steps to run (t_0 .. t_{n-1})
    range: [1, 100000000]
    read_only: true
  command_timeout_s:
    type: double
    default: 5.0
    unit: s
    description: wall-clock wait for a command before a fault [s]
    range: [0.001, 600.0]
  load_cell_noise_std_N:
    type: double
    default: -1.0
    unit: N
    description: "load-cell noise, 1 sigma [N]; negative: the scenario's value. Takes effect from the next step."
    range: [-1.0, 1000.0]
  realtime:
    type: bool
    default: false
    description: wall-clock stepping instead of lockstep
    read_only: true
  branch_force_limit_N:
    type: double
    default: -1.0
    unit: N
    description: "internal-force limit [N]; negative: plant.yaml's value (3000 N). Beyond it the drives stop
      and the run ends."
    range: [-1.0, 1.0e+6]
    read_only: true
  status_period_s:
    type: double
    default: 0.25
    unit: s
    description: wall period of the running status (step, sim time, published counts) on /diagnostics [s]
    range: [0.01, 60.0]
    read_only: true
  clock_every_n_steps:
    type: integer
    default: 10
    unit: steps
    description: "publish /clock every n-th step (10: 100 Hz at 1 kHz) and at the last one; no node needs it
      at every step (lockstep nodes take sim time from the stamps they handle)"
    range: [1, 1000000]
    read_only: true
  record_block_steps: shared
  max_consecutive_late:
    type: integer
    default: 20
    unit: steps
    description: "real time: consecutive steps with a late command (the last one held) after which the run
      stops with a watchdog fault"
    range: [1, 1000000]
    read_only: true
  deadline_fraction:
    type: double
    default: 0.8
    unit: "-"
    description: "real time: the commands of tick k are due this fraction of a period after measurement k is
      published (the rest is the plant's integration)"
    range: [0.1, 1.0]
    read_only: true
  lockstep_rate:
    type: double
    default: 0.0
    unit: "-"
    description: "lockstep: at most this many sim seconds per wall second (1.0: real time, for watching;
      pusupu run --rate); 0: as fast as the chain runs"
    range: [0.0, 1000.0]
    read_only: true
  realtime_priority: shared
