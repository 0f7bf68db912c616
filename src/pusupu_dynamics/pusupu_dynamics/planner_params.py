"""The ``planner`` node's parameters (no ROS): the schema ``schema/planner.yaml``,
declared by the node, checked by ``pusupu run``."""

from pusupu_common.param_schema import load_schema, require
from pusupu_common.params import MIN_BLOCK_STEPS, RECORD_QUEUE_DEPTH

#: the planner has fewer than lookahead_steps + record_block_steps steps of setpoints out
#: beyond the plant's step (pusupu_dynamics.lookahead), in blocks of at least
#: MIN_BLOCK_STEPS steps; those blocks must fit the block topics' KEEP_ALL history, or a
#: reliable publish blocks on unacknowledged samples and fails, and the planner dies
#: (this bound, from the earlier rule's 2 * lookahead_steps + 1, leaves room to spare)
MAX_LOOKAHEAD_STEPS = (RECORD_QUEUE_DEPTH - 1) // 2 * MIN_BLOCK_STEPS

SCHEMA = load_schema("pusupu_dynamics", "planner")
require(SCHEMA, "lookahead_steps", range=(1, MAX_LOOKAHEAD_STEPS))
