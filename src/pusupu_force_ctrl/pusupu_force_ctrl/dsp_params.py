"""The ``dsp`` node's parameters (no ROS): declared by the node, checked by ``pusupu run``."""

from pusupu_common.params import (Param, Schema, config_dir_param, control_rate_param, realtime_priority_param,
                                  record_block_param, state_every_param)

SCHEMA = Schema("dsp", [
    Param("controller", "string", "fofpid", "force controller of branch 6", choices=("pi", "fuzzy_pid", "fofpid"),
          read_only=True),
    Param("redundant", "bool", True, "false: branch 6 disconnected, zero torque", read_only=True),
    control_rate_param(),
    state_every_param(),
    config_dir_param(),
    record_block_param(),
    realtime_priority_param(),
])
