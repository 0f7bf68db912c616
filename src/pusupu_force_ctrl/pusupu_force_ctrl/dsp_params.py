"""The ``dsp`` node's parameters (no ROS): declared by the node, checked by ``pusupu run``."""

from pusupu_common.params import (Param, Schema, config_dir_param, control_rate_param, realtime_priority_param,
                                  record_block_param, state_every_param)

SCHEMA = Schema("dsp", [
    Param("controller", "string", "fofpid", "force controller of branch 6", choices=("pi", "fuzzy_pid", "fofpid"),
          read_only=True),
    Param("redundant", "bool", True, "false: branch 6 disconnected, zero torque", read_only=True),
    Param("link_delay_periods", "integer", 0, "PMAC -> DSP setpoint link: transport delay in control periods "
          "(the scenario's link.delay_periods)", range=(0, 1_000_000), read_only=True),
    Param("setpoint_hold_periods", "integer", 1, "PMAC -> DSP setpoint link: a new setpoint every n control "
          "periods (control rate / the scenario's link.setpoint_rate_hz)", range=(1, 1_000_000), read_only=True),
    control_rate_param(),
    state_every_param(),
    config_dir_param(),
    record_block_param(),
    realtime_priority_param(),
])
