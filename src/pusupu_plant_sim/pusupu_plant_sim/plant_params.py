"""The ``plant`` node's parameters (no ROS): declared by the node, checked by ``pusupu run``."""

from pusupu_common.params import (Param, Schema, config_dir_param, control_rate_param, realtime_priority_param,
                                  record_block_param, scenario_file_param)

SCHEMA = Schema("plant", [
    scenario_file_param(),
    control_rate_param(),
    config_dir_param(),
    Param("n_steps", "integer", 1, "steps to run (t_0 .. t_{n-1})", range=(1, 100_000_000), read_only=True),
    Param("command_timeout_s", "double", 5.0, "wall-clock wait for a command before a fault [s]",
          range=(0.001, 600.0)),
    Param("load_cell_noise_std_N", "double", -1.0, "load-cell noise, 1 sigma [N]; negative: the scenario's "
          "value. Takes effect from the next step.", range=(-1.0, 1000.0)),
    Param("realtime", "bool", False, "wall-clock stepping instead of lockstep", read_only=True),
    Param("branch_force_limit_N", "double", -1.0, "internal-force limit [N]; negative: plant.yaml's value "
          "(3000 N). Beyond it the drives stop and the run ends.", range=(-1.0, 1.0e6), read_only=True),
    Param("status_period_s", "double", 0.25, "wall period of the running status (step, sim time, published "
          "counts) on /diagnostics [s]", range=(0.01, 60.0), read_only=True),
    Param("clock_every_n_steps", "integer", 10, "publish /clock every n-th step (10: 100 Hz at 1 kHz) and at "
          "the last one; no node needs it at every step (lockstep nodes take sim time from the stamps they "
          "handle)", range=(1, 1_000_000), read_only=True),
    record_block_param(),
    Param("max_consecutive_late", "integer", 20, "real time: consecutive steps with a late command (the last "
          "one held) after which the run stops with a watchdog fault", range=(1, 1_000_000), read_only=True),
    Param("deadline_fraction", "double", 0.8, "real time: the commands of tick k are due this fraction of a "
          "period after measurement k is published (the rest is the plant's integration)", range=(0.1, 1.0),
          read_only=True),
    Param("lockstep_rate", "double", 0.0, "lockstep: at most this many sim seconds per wall second (1.0: "
          "real time, for watching; pusupu run --rate); 0: as fast as the chain runs", range=(0.0, 1000.0),
          read_only=True),
    realtime_priority_param(),
])
