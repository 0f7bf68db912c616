"""The ``pmac`` node's parameters (no ROS): declared by the node, checked by ``pusupu run``."""

from pusupu_common.params import (Param, Schema, config_dir_param, control_rate_param, realtime_priority_param,
                                  record_block_param, state_every_param)

SCHEMA = Schema("pmac", [
    Param("controller", "string", "imc", "position controller of axes 1-5", choices=("three_loop", "imc"),
          read_only=True),
    Param("inject_nan_at_step", "integer", -1, "TEST ONLY (fault injection): publish a NaN speed command for "
          "axis 1 at this step; -1: never", range=(-1, 100_000_000), read_only=True),
    Param("inject_stall_at_step", "integer", -1, "TEST ONLY (fault injection): stall 0.2 s of wall time before "
          "the command of this step (a late controller); -1: never", range=(-1, 100_000_000), read_only=True),
    control_rate_param(),
    state_every_param(),
    config_dir_param(),
    record_block_param(),
    realtime_priority_param(),
])
