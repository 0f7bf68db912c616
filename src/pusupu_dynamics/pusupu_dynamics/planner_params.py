"""The ``planner`` node's parameters (no ROS): declared by the node, checked by ``pusupu run``."""

from pusupu_common.params import (MIN_BLOCK_STEPS, RECORD_QUEUE_DEPTH, Param, Schema, config_dir_param,
                                  control_rate_param, record_block_param, scenario_file_param)

#: the planner has fewer than lookahead_steps + record_block_steps steps of setpoints out
#: beyond the plant's step (pusupu_dynamics.lookahead), in blocks of at least
#: MIN_BLOCK_STEPS steps; those blocks must fit the block topics' KEEP_ALL history, or a
#: reliable publish blocks on unacknowledged samples and fails, and the planner dies
#: (this bound, from the earlier rule's 2 * lookahead_steps + 1, leaves room to spare)
MAX_LOOKAHEAD_STEPS = (RECORD_QUEUE_DEPTH - 1) // 2 * MIN_BLOCK_STEPS

SCHEMA = Schema("planner", [
    scenario_file_param(),
    control_rate_param(),
    config_dir_param(),
    Param("duration_s", "double", 1.0, "planned duration, trajectory plus settling [s]", range=(0.0, 1.0e6),
          read_only=True),
    Param("lookahead_steps", "integer", 50, "setpoints published ahead of /clock (at most "
          f"{MAX_LOOKAHEAD_STEPS}: twice it, in blocks, must fit the block topics' queue of "
          f"{RECORD_QUEUE_DEPTH})",
          range=(1, MAX_LOOKAHEAD_STEPS)),
    record_block_param(),
])
