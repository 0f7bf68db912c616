"""The graph contract, as plain data (no ROS import): what the nodes, the recorder, the
player, the orchestrator, the analysis, the docs and the tests agree on.

* the node names (:data:`NODES`, :data:`MODEL_NODES`, :data:`CHAIN_NODES`);
* the branch numbering: branches 1-6 are indices 0-5, axes 1-5 are position-controlled
  (the PMAC), branch 6 (index :data:`REDUNDANT_BRANCH`) is the redundant,
  force-controlled one (the DSP);
* every topic once (:data:`TOPICS`): its name, message type ("pkg/msg/Type"), QoS as
  plain data (:class:`Qos`; rclpy profiles are made from it by
  ``pusupu_ros.qos``), publisher, subscribers, the numeric fields its in-loop readers take
  (the fast layout) and the strings and array lengths every message of a lockstep
  publisher has (:data:`LAYOUTS`);
* the signals analysis takes from a run's bag (:data:`SIGNAL_FIELDS`) and the SI unit of
  every signal (:data:`UNITS`);
* the ``/diagnostics`` statuses and key names the nodes write and the orchestrator and
  the analysis read (``STATUS_*``, ``KEY_*``, :data:`TIMING_KEYS_REALTIME`...).

Time: step k of a run is at t_k = k * dt exactly, with dt a whole number of nanoseconds
(:mod:`pusupu_common.timebase`); every message of step k carries the stamp t_k.
:func:`topics_markdown` renders the topic table for the reference docs.
"""

from __future__ import annotations

from dataclasses import dataclass

from pusupu_common.params import RECORD_QUEUE_DEPTH

# --------------------------------------------------------------------------- nodes

NODES = ("recorder", "planner", "pmac", "dsp", "plant")      # start order; stopped in reverse
MODEL_NODES = ("planner", "pmac", "dsp", "plant")           # the nodes of the model (not the recorder)
# the critical chain (plant -> pmac, dsp -> plant): SCHED_FIFO at --chain-priority; each
# reports its scheduling (KEY_SCHEDULING) in its configured status
CHAIN_NODES = ("plant", "pmac", "dsp")
RECORD_PUBLISHERS = ("plant", "pmac", "dsp")                # the nodes that send record blocks

# --------------------------------------------------------------------------- branches

# Branch numbering (Dou Fig. 6): branches 1-6 are indices 0-5 of tau = (F_q1 .. F_q6, M_c);
# axes 1-5 (indices 0-4) are position-controlled, branch 6 is the redundant,
# force-controlled one; M_c is tau's last entry.
BRANCHES = 6
REDUNDANT_BRANCH = 5            # index of branch 6
POSITION_AXES = REDUNDANT_BRANCH    # axes 1-5: the branches before the redundant one
AXIS_NAMES = tuple(f"axis_{i}" for i in range(1, BRANCHES + 1))
POSITION_AXIS_NAMES = AXIS_NAMES[:POSITION_AXES]
FORCE_AXIS_NAME = AXIS_NAMES[REDUNDANT_BRANCH]

# --------------------------------------------------------------------------- QoS


@dataclass(frozen=True)
class Qos:
    """A QoS profile as plain data (the words of ROS 2's policies, lower case)."""
    reliability: str                 # "reliable" or "best_effort"
    durability: str                  # "volatile" or "transient_local"
    history: str                     # "keep_last" or "keep_all"
    depth: int

    def text(self) -> str:
        """``reliable, keep-last 10, volatile`` (the docs' words)."""
        hist = f"keep-last {self.depth}" if self.history == "keep_last" else f"keep-all (depth {self.depth})"
        return f"{self.reliability.replace('_', ' ')}, {hist}, {self.durability.replace('_', '-')}"


# Every lockstep topic: reliable. The in-loop readers (pmac, dsp, plant) never fall
# behind by construction (the plant publishes step k+1 only after both commands of step k
# arrived; the setpoints travel in blocks on RECORD_QOS), so a short keep-last writer
# history loses nothing for them, and, unlike KEEP_ALL, an observer that reads slowly
# (``ros2 topic echo``, a plotting tool) cannot stall the writer: it just misses samples.
# The recorder does not read these topics: it gets every message from the record blocks
# (RECORD_QOS below), so "nothing lost" no longer depends on them.
DATA_QOS = Qos("reliable", "volatile", "keep_last", 10)
# /clock as ROS 2 publishes it elsewhere is best effort; ours is reliable like the data.
CLOCK_QOS = DATA_QOS
# The record blocks: reliable and KEEP_ALL (the recorder must get every block; a block
# carries many messages, so this stream is a few messages per second per node).
RECORD_QOS = Qos("reliable", "volatile", "keep_all", RECORD_QUEUE_DEPTH)
# /diagnostics: statuses are few but each one matters (a fault, the final counts), and a
# node reports as soon as it configures, possibly before DDS has matched its writer with
# the recorder's new reader. Transient-local keeps the last statuses for a reader that
# matches late, so none is lost; volatile readers (ros2 topic echo) still match.
DIAGNOSTICS_QOS = Qos("reliable", "transient_local", "keep_last", 100)
# The orchestrator's pause / resume / step of a lockstep run (TOPIC_RUN_CONTROL).
# Transient-local: a request sent before the plant has subscribed (a pause while the run
# starts up) reaches it when it does, in order with the later ones.
RUN_CONTROL_QOS = Qos("reliable", "transient_local", "keep_last", 100)
QOS = {"data": DATA_QOS, "record": RECORD_QOS, "diagnostics": DIAGNOSTICS_QOS}


def recorder_qos(topic: str, depth: int) -> Qos:
    """What the recorder subscribes to a directly recorded topic with: reliable, keep-last
    ``depth``; transient-local for ``/diagnostics`` (to get the statuses a writer sent
    before the recorder's reader matched it), else volatile."""
    return Qos("reliable", DIAGNOSTICS_QOS.durability if topic == TOPIC_DIAGNOSTICS else "volatile",
               "keep_last", int(depth))


# --------------------------------------------------------------------------- topics

NAMESPACE = "/pusupu"
TOPIC_CLOCK = "/clock"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
TOPIC_DIAGNOSTICS = "/diagnostics"
DIAGNOSTICS_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
TOPIC_PARAMETER_EVENTS = "/parameter_events"
PARAMETER_EVENT_TYPE = "rcl_interfaces/msg/ParameterEvent"
TOPIC_JOINT_STATES = f"{NAMESPACE}/joint_states"
TOPIC_LOAD_CELL = f"{NAMESPACE}/load_cell"
TOPIC_PLATFORM_POSE = f"{NAMESPACE}/platform_pose"
TOPIC_SLIDER_REFERENCE = f"{NAMESPACE}/slider_reference"
TOPIC_FORCE_SETPOINT = f"{NAMESPACE}/force_setpoint"
TOPIC_PMAC_COMMAND = f"{NAMESPACE}/pmac/command"
TOPIC_DSP_COMMAND = f"{NAMESPACE}/dsp/command"
TOPIC_PMAC_STATE = f"{NAMESPACE}/pmac/state"
TOPIC_DSP_STATE = f"{NAMESPACE}/dsp/state"
TOPIC_RECORD = f"{NAMESPACE}/record"
TOPIC_SETPOINTS = f"{NAMESPACE}/setpoints"
RECORD_BLOCK_TYPE = "pusupu_msgs/msg/RecordBlock"

# The orchestrator's pause / resume / step of a lockstep run, to the plant
# (std_msgs/msg/Int64: RUN_RESUME, RUN_PAUSE, or N > 0 steps while paused). A control
# channel, not data: outside TOPICS and not in the bag; the plant's statuses on
# /diagnostics (STATUS_PAUSED, KEY_PAUSED) say what it did, and those are recorded.
TOPIC_RUN_CONTROL = f"{NAMESPACE}/run_control"
RUN_CONTROL_TYPE = "std_msgs/msg/Int64"
RUN_RESUME = -1
RUN_PAUSE = 0


@dataclass(frozen=True)
class Topic:
    """One row of the graph contract (:data:`TOPICS`)."""
    name: str
    type: str                        # "pkg/msg/Type"
    qos: str                         # "data", "record" or "diagnostics" (:data:`QOS`)
    publisher: str                   # the node that publishes it ("every node" for /diagnostics)
    subscribers: tuple               # the graph's nodes that read it (the orchestrator waits for them)
    rate: str                        # for the docs
    fields: tuple = ()               # the numeric fields its readers take in place (fast layout),
                                     # after the stamp; () if no node reads it in place
    recorded: str = "block"          # "block": in its publisher's record blocks; "direct": subscribed
    carrier: str = "own"             # how its in-graph readers get it: "own" topic, or "setpoints": inside
                                     # the planner's setpoint blocks (its own topic is for observers)

    @property
    def qos_profile(self) -> Qos:
        return QOS[self.qos]


_CONTROLLER_STATE_FIELDS = ("step", "reference", "measured", "error", "output", "saturated")

# The graph contract: every topic, once. The nodes take names, QoS and fast layouts from
# here; the orchestrator waits for these pairs and tells the recorder what to record; the
# docs' topic table is this table (topics_markdown).
TOPICS = (
    Topic(TOPIC_CLOCK, CLOCK_TYPE, "data", "plant", ("planner",),
          "every `clock_every_n_steps`-th step: 10 (100 Hz) by default", ("clock.sec", "clock.nanosec")),
    Topic(TOPIC_JOINT_STATES, "sensor_msgs/msg/JointState", "data", "plant", ("pmac",), "per step",
          ("position", "velocity", "effort")),
    Topic(TOPIC_LOAD_CELL, "geometry_msgs/msg/WrenchStamped", "data", "plant", ("dsp",), "per step",
          ("wrench.force.z",)),
    Topic(TOPIC_PLATFORM_POSE, "geometry_msgs/msg/PoseStamped", "data", "plant", (), "per step",
          ("pose.position.x", "pose.position.y", "pose.position.z", "pose.orientation.x", "pose.orientation.y",
           "pose.orientation.z", "pose.orientation.w")),
    Topic(TOPIC_SLIDER_REFERENCE, "sensor_msgs/msg/JointState", "data", "planner", ("pmac",),
          "per step, 41-100 steps ahead; pmac takes it from the setpoint blocks", ("position", "velocity"),
          carrier="setpoints"),
    Topic(TOPIC_FORCE_SETPOINT, "pusupu_msgs/msg/ForceDistribution", "data", "planner", ("dsp",),
          "per step, 41-100 steps ahead; dsp takes it from the setpoint blocks",
          ("step", "method", "branch_force", "constraint_torque", "generalized_force", "condition_number",
           "residual"), carrier="setpoints"),
    Topic(TOPIC_PMAC_COMMAND, "pusupu_msgs/msg/AxisCommand", "data", "pmac", ("plant",), "per step",
          ("step", "mode", "command")),
    Topic(TOPIC_DSP_COMMAND, "pusupu_msgs/msg/AxisCommand", "data", "dsp", ("plant",), "per step",
          ("step", "mode", "command")),
    Topic(TOPIC_PMAC_STATE, "pusupu_msgs/msg/ControllerState", "data", "pmac", (),
          "every `state_every_n_steps`-th step: 10 (100 Hz) by default", _CONTROLLER_STATE_FIELDS),
    Topic(TOPIC_DSP_STATE, "pusupu_msgs/msg/ControllerState", "data", "dsp", (),
          "every `state_every_n_steps`-th step: 10 (100 Hz) by default", _CONTROLLER_STATE_FIELDS),
    Topic(TOPIC_DIAGNOSTICS, DIAGNOSTICS_TYPE, "diagnostics", "every node", ("recorder",),
          "on events; plant every 0.25 s wall, recorder every 1 s wall", recorded="direct"),
    Topic(TOPIC_SETPOINTS, RECORD_BLOCK_TYPE, "record", "planner", ("pmac", "dsp", "recorder"),
          "one block per `record_block_steps` steps (50), 41-100 steps ahead", recorded="no"),
    Topic(TOPIC_RECORD, RECORD_BLOCK_TYPE, "record", "plant, pmac, dsp", ("recorder",),
          "one block per `record_block_steps` steps (50) per node, and at the end", recorded="no"),
)
TOPIC = {t.name: t for t in TOPICS}

# type strings of every recorded topic (name -> "pkg/msg/Type"), in the table's order
TOPIC_TYPES = {t.name: t.type for t in TOPICS if t.recorded != "no"}
# the topics the recorder gets from the record blocks / subscribes to directly
BLOCK_TOPICS = [t.name for t in TOPICS if t.recorded == "block"]
DIRECT_TOPICS = [t.name for t in TOPICS if t.recorded == "direct"]
# the topics whose messages travel inside the planner's setpoint blocks (no DDS topic of their own)
SETPOINT_TOPICS = [t.name for t in TOPICS if t.carrier == "setpoints"]
# where the recorder takes record blocks from
BLOCK_SOURCES = (TOPIC_RECORD, TOPIC_SETPOINTS)

# The graph's expected wiring: topic -> (publishing node, subscribing nodes). The
# orchestrator waits until every one of these pairs is in the graph before the plant
# starts. The record topic has several publishers (RECORD_PUBLISHERS); it is not here.
GRAPH = {t.name: (t.publisher, t.subscribers) for t in TOPICS
         if t.subscribers and t.carrier == "own" and t.name not in (TOPIC_DIAGNOSTICS, TOPIC_RECORD)}

# the stamp of a message with a std_msgs/Header, as field paths
STAMP_FIELDS = ("header.stamp.sec", "header.stamp.nanosec")

# The strings and array lengths every message of a lockstep publisher has (its fast
# layout; numbers are patched in per message): field path -> the strings of a string
# field or string array, or the length of a number array. A field not named is an empty
# string or array. ``/pusupu/*/state`` also carry ``controller``: the controller's name,
# known per run only.
LAYOUTS = {
    TOPIC_CLOCK: {},
    TOPIC_JOINT_STATES: {"name": AXIS_NAMES, "position": BRANCHES, "velocity": BRANCHES, "effort": BRANCHES},
    TOPIC_SLIDER_REFERENCE: {"name": AXIS_NAMES, "position": BRANCHES, "velocity": BRANCHES},
    TOPIC_LOAD_CELL: {"header.frame_id": f"branch_{REDUNDANT_BRANCH + 1}_load_cell"},
    TOPIC_PLATFORM_POSE: {"header.frame_id": "base"},
    TOPIC_FORCE_SETPOINT: {},
    TOPIC_PMAC_COMMAND: {"axis_names": POSITION_AXIS_NAMES, "command": POSITION_AXES},
    TOPIC_DSP_COMMAND: {"axis_names": (FORCE_AXIS_NAME,), "command": 1},
    **{t: {"axis_names": names, **{f: len(names) for f in ("reference", "measured", "error", "output")}}
       for t, names in ((TOPIC_PMAC_STATE, POSITION_AXIS_NAMES), (TOPIC_DSP_STATE, (FORCE_AXIS_NAME,)))},
}

# --------------------------------------------------------------------------- signals

# The signals analysis takes from a run's bag: topic -> {signal: (field paths, values per
# message)}; the steps of a run are those present on every one of these topics (the
# commands: not in real time).
SIGNAL_FIELDS = {
    TOPIC_JOINT_STATES: {"encoder_position_m": (("position",), BRANCHES), "branch_force_N": (("effort",), BRANCHES)},
    TOPIC_LOAD_CELL: {"load_cell_N": (("wrench.force.z",), 1)},
    TOPIC_PLATFORM_POSE: {},
    TOPIC_SLIDER_REFERENCE: {"slider_reference_m": (("position",), BRANCHES)},
    TOPIC_FORCE_SETPOINT: {"branch_force_reference_N": (("branch_force",), BRANCHES)},
    TOPIC_PMAC_COMMAND: {"speed_command_rad_s": (("command",), POSITION_AXES)},
    TOPIC_DSP_COMMAND: {"torque_command_Nm": (("command",), 1)},
}
# the pose, read on request: position [m] and orientation quaternion of the platform
POSE_FIELDS = {"pose_position_m": (("pose.position.x", "pose.position.y", "pose.position.z"), 3),
               "pose_quaternion": (("pose.orientation.x", "pose.orientation.y", "pose.orientation.z",
                                    "pose.orientation.w"), 4)}
POSE_COMPONENTS = ("x", "y", "z", "alpha", "beta", "gamma")

# Unit of every signal a run gives (the names of the run's signals and of a single-axis
# run's signals.npz); for a vector, one unit per component when they differ.
UNITS: dict[str, str | tuple[str, ...]] = {
    "t_s": "s",
    "slider_reference_m": "m", "encoder_position_m": "m", "slider_position_m": "m", "position_error_m": "m",
    "branch_force_N": "N", "branch_force_reference_N": "N", "load_cell_N": "N",
    "speed_command_rad_s": "rad/s", "torque_command_Nm": "N m", "motor_torque_Nm": "N m",
    "constraint_torque_Nm": "N m",
    "pose": ("m", "m", "m", "rad", "rad", "rad"),
    # single-axis runs (one drive)
    "reference_m": "m", "position_m": "m", "error_m": "m", "current_A": "A",
}

# --------------------------------------------------------------------------- /diagnostics

# the statuses and keys the orchestrator and the analysis read (one definition for the
# nodes that write them and the code that reads them)
STATUS_CONFIGURED = "configured"
STATUS_RUN_COMPLETE = "run complete"
STATUS_COUNTS_NAME = "counts"          # the recorder's counts status: name "recorder: counts"
# every status a run's node sends carries the run's token under this key
RUN_TOKEN_KEY = "run_token"
KEY_STEP = "step"
KEY_T_S = "t_s"
# the plant held at KEY_STEP by a pause ("true"/"false"), in every status; STATUS_PAUSED
# when a hold starts, STATUS_RESUMED when a resume ends it
KEY_PAUSED = "paused"
STATUS_PAUSED = "paused"
STATUS_RESUMED = "resumed"
KEY_SUBSTEPS = "substeps"
# the plant's configured status: the load-cell noise it starts with, 1 sigma [N] (a bag
# alone then tells the noise its summary reports)
KEY_LOAD_CELL_NOISE = "load_cell_noise_std_N"
KEY_LOAD_CELL_CLIPPED = "load_cell_clipped"   # the plant's load-cell readings beyond its range so far
# plant's, pmac's and dsp's configured status: the scheduling the process runs under
# (pusupu_common.realtime.apply_priority)
KEY_SCHEDULING = "scheduling"
RECORDED_PREFIX = "recorded "
# the published counts: key-values "published TOPIC": n in a node's final status
COUNT_PREFIX = "published "
# an ERROR status's cause, as a key-value (never read from the message text): the plant's
# command timeout makes the orchestrator look for the node that stalled the lockstep
KEY_FAULT = "fault"
FAULT_COMMAND_TIMEOUT = "command_timeout"
# the plant's timing keys (pusupu_common.realtime.TickTiming): real time's servo loop
# (late ticks, lateness against each tick's deadline, lag behind the schedule) and
# lockstep's, where nothing can be late (the steps, each one's round trip)
TIMING_KEYS_REALTIME = ("ticks", "late_ticks", "late_pmac", "late_dsp", "max_consecutive_late",
                        "lateness_median_us", "lateness_p99_us", "lateness_max_us", "lag_s", "lag_max_s")
TIMING_KEYS_LOCKSTEP = ("ticks", "round_trip_median_us", "round_trip_p99_us", "round_trip_max_us")


# the summary keys only a live run (``pusupu run``) knows: never in the summary that
# ``pusupu analyze`` recomputes from a bag
LIVE_SUMMARY_KEYS = ("nodes", "ros_domain_id", "cpu_s_during_run", "cpu_us_per_step", "wall_time_s",
                     "real_time_factor", "fault", "finish_error", "dou_example", "max_abs_diff_vs_inprocess",
                     "startup", "parameters_locked")


def timing_keys(realtime: bool) -> tuple[str, ...]:
    """The plant's timing keys in real time or in lockstep."""
    return TIMING_KEYS_REALTIME if realtime else TIMING_KEYS_LOCKSTEP


def counts_of_values(values) -> dict[str, int]:
    """The ``published TOPIC`` counts among a status's key-values (``{key: value}``)."""
    return {k[len(COUNT_PREFIX):]: int(v) for k, v in values.items() if k.startswith(COUNT_PREFIX)}


# --------------------------------------------------------------------------- docs

def topics_markdown() -> str:
    """The topic table of the reference docs, from :data:`TOPICS`."""
    rows = ["| topic | type | publisher | subscribers | rate | QoS | recorded |", "|---|---|---|---|---|---|---|"]
    rec = {"block": "from its publisher's blocks", "direct": "subscribed", "no": "no (carries the others)"}
    for t in TOPICS:
        name = f"`{t.name}`" if t.carrier == "own" else f"`{t.name}` (also in `{TOPIC_SETPOINTS}`)"
        rows.append(f"| {name} | {t.type} | {t.publisher} | {', '.join(t.subscribers) or '(observers)'} | "
                    f"{t.rate} | {t.qos_profile.text()} | {rec[t.recorded]} |")
    return "\n".join(rows)
