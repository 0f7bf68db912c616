"""A bag as a graph run records it, written from an in-process run (no ROS graph).

:func:`write_run_bag` steps a scenario with :func:`pusupu_sim.engine.run_in_process`
and writes, with the project's recorder writer (:class:`pusupu_bag.writer.BagWriter`),
the topics and message counts a ``pusupu run`` bag of the same scenario has: every
lockstep topic once per step in its publisher's CDR template (padded to 4 bytes as the
record blocks carry them), ``/clock`` and the controller states every 10th step, the
nodes' statuses on ``/diagnostics`` (configured, planned, the plant's every 250 steps, the
final ones with their ``published`` counts, all with a run token) and ``/parameter_events``
(empty unless ``parameter_events`` are given). The signals the engine does not keep (velocities, the states'
internals) are zero. Used by the analyze tests and ``bench/bench_analyze.py``.
"""
from __future__ import annotations

from pathlib import Path

import yaml


def tour_scenario(folder: Path, duration_s: float, name: str = "tour") -> Path:
    """``tuning_waypoints``' four-pose tour repeated for about ``duration_s`` seconds."""
    from pusupu_scenarios.scenario_files import scenario_dir
    data = yaml.safe_load((scenario_dir() / "tuning_waypoints.yaml").read_text())
    traj = data["trajectory"]
    legs = max(1, int((duration_s - data["settle_s"]) / 0.8 + 1e-9))     # at most duration_s
    base = traj["poses"][:-1]
    traj["poses"] = [base[i % len(base)] for i in range(legs)] + [base[0]]
    traj["times_s"] = [round(0.8 * i, 6) for i in range(legs + 1)]
    path = Path(folder) / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def run_folder_around(bag: Path, scenario: Path, folder: Path, link: bool = False) -> Path:
    """A run folder as ``pusupu run`` prepares it for ``scenario`` (``config/``,
    ``params.yaml``; nothing started) with ``bag`` as its bag: copied, or linked
    (``link``: a bag too big to copy)."""
    import shutil

    from pusupu_bringup.orchestrator import GraphRun
    GraphRun(str(scenario), progress=False).prepare(out=str(folder))
    if link:
        (folder / "bag").symlink_to(Path(bag).absolute(), target_is_directory=True)
    else:
        shutil.copytree(bag, folder / "bag")
    return folder


def _values(tpl, given: dict) -> list:
    out = []
    for f in tpl.fields:
        if f in given:
            out.append(given[f])
            continue
        _, code, count = tpl.field_offsets[f]
        zero = False if code == "?" else 0
        out.append([zero] * count if count else zero)
    return out


def write_run_bag(scenario_path: Path, bag_dir: Path, position_controller: str = "imc",
                  force_controller: str = "fofpid", run_token: str = "0123456789abcdef",
                  parameter_events=()) -> dict:
    """The bag of ``scenario_path`` as a graph run would record it; returns
    ``{"steps", "messages", "record"}`` (the in-process RunRecord). ``parameter_events``:
    ``(node, step, {parameter: float value})`` each (a negative step counts from the end:
    -1 is the last step), a ParameterEvent as the node sends it on a change accepted after
    it handled that step (stamped with its sim time), recorded at that log time."""
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.serialization import serialize_message

    from pusupu_bringup import graph_params as gp
    from pusupu_sim.engine import run_in_process
    from pusupu_bag.writer import BagWriter
    from pusupu_scenarios.scenario import load_robot_scenario
    from pusupu_ros import lockstep as ls
    from pusupu_ros.node_base import RUN_TOKEN_KEY
    from pusupu_common.timebase import control_period_ns
    from pusupu_dynamics.kinematics import orientation_quaternion
    from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterType, ParameterValue

    sc = load_robot_scenario(str(scenario_path))
    rec = run_in_process(sc, position_controller, force_controller)
    n = len(rec.t_s)
    dt = control_period_ns(sc.control_rate_hz)
    tpl = {t: ls.template_of(t, controller=c) for t, c in (
        (ls.TOPIC_CLOCK, None), (ls.TOPIC_JOINT_STATES, None), (ls.TOPIC_LOAD_CELL, None),
        (ls.TOPIC_PLATFORM_POSE, None), (ls.TOPIC_SLIDER_REFERENCE, None), (ls.TOPIC_FORCE_SETPOINT, None),
        (ls.TOPIC_PMAC_COMMAND, None), (ls.TOPIC_DSP_COMMAND, None), (ls.TOPIC_PMAC_STATE, position_controller),
        (ls.TOPIC_DSP_STATE, force_controller))}
    published = {node: {} for node in ("planner", "pmac", "dsp", "plant")}
    publisher = {t.name: t.publisher for t in ls.TOPICS}
    with BagWriter(bag_dir, mcap_name="bag_0.mcap") as w:
        for topic, type_name in {**ls.TOPIC_TYPES, **gp.EXTRA_TOPICS}.items():
            w.add_topic(topic, type_name)

        def put(topic, values, t_ns):
            data = tpl[topic].encode(*_values(tpl[topic], values))
            w.write(topic, data + bytes(-len(data) % 4), t_ns)
            node = publisher[topic]
            published[node][topic] = published[node].get(topic, 0) + 1

        def status(node, message, values, t_ns, counts=False):
            published[node][ls.TOPIC_DIAGNOSTICS] = published[node].get(ls.TOPIC_DIAGNOSTICS, 0) + 1
            if counts:        # this status included, as CountedDiagnostics counts
                values = {**values, **{ls.COUNT_PREFIX + t: c for t, c in sorted(published[node].items())}}
            values = {**values, RUN_TOKEN_KEY: run_token}
            sec, nsec = divmod(t_ns, 1_000_000_000)
            arr = DiagnosticArray(status=[DiagnosticStatus(
                level=DiagnosticStatus.OK, name=f"{node}: status", message=message, hardware_id=node,
                values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])])
            arr.header.stamp = Time(sec=sec, nanosec=nsec)
            w.write(ls.TOPIC_DIAGNOSTICS, bytes(serialize_message(arr)), t_ns)

        timing = {k: 0 for k in ls.TIMING_KEYS_LOCKSTEP}
        status("planner", "planned", {"steps": n, "method": "non_redundant" if not sc.redundant else sc.distribution},
               0)
        status("pmac", ls.STATUS_CONFIGURED, {"controller": position_controller}, 0)
        status("dsp", ls.STATUS_CONFIGURED, {"controller": force_controller}, 0)
        status("plant", ls.STATUS_CONFIGURED, {ls.KEY_SUBSTEPS: rec.meta.get("n_substeps"), "n_steps": n,
                                                ls.KEY_LOAD_CELL_NOISE: sc.plant_config.load_cell.noise_std_N}, 0)
        zero6 = [0.0] * 6
        for k in range(n):
            t = k * dt
            sec, nsec = divmod(t, 1_000_000_000)
            stamp = {"header.stamp.sec": sec, "header.stamp.nanosec": nsec}
            if k % 10 == 0:
                put(ls.TOPIC_CLOCK, {"clock.sec": sec, "clock.nanosec": nsec}, t)
            p = rec.pose[k]
            q = orientation_quaternion(float(p[3]), float(p[4]), float(p[5]))
            put(ls.TOPIC_SLIDER_REFERENCE, {**stamp, "position": rec.slider_reference_m[k].tolist(),
                                            "velocity": zero6}, t)
            put(ls.TOPIC_FORCE_SETPOINT, {**stamp, "step": k, "branch_force": rec.branch_force_reference_N[k].tolist()},
                t)
            put(ls.TOPIC_JOINT_STATES, {**stamp, "position": rec.encoder_position_m[k].tolist(),
                                        "velocity": zero6, "effort": rec.branch_force_N[k].tolist()}, t)
            put(ls.TOPIC_LOAD_CELL, {**stamp, "wrench.force.z": float(rec.load_cell_N[k])}, t)
            put(ls.TOPIC_PLATFORM_POSE, {**stamp, "pose.position.x": float(p[0]), "pose.position.y": float(p[1]),
                                         "pose.position.z": float(p[2]), "pose.orientation.x": float(q[0]),
                                         "pose.orientation.y": float(q[1]), "pose.orientation.z": float(q[2]),
                                         "pose.orientation.w": float(q[3])}, t)
            put(ls.TOPIC_PMAC_COMMAND, {**stamp, "step": k, "command": rec.speed_command_rad_s[k].tolist()}, t)
            put(ls.TOPIC_DSP_COMMAND, {**stamp, "step": k, "command": [float(rec.torque_command_Nm[k])]}, t)
            if k % 10 == 0:
                put(ls.TOPIC_PMAC_STATE, {**stamp, "step": k}, t)
                put(ls.TOPIC_DSP_STATE, {**stamp, "step": k}, t)
            for node, step, values in parameter_events:
                if step % n == k:
                    ev = ParameterEvent(node="/" + node, stamp=Time(sec=sec, nanosec=nsec), changed_parameters=[
                        Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                                  double_value=float(v)))
                        for name, v in values.items()])
                    w.write(gp.TOPIC_PARAMETER_EVENTS, bytes(serialize_message(ev)), t)
            if k % 250 == 249:
                status("plant", "running", {ls.KEY_STEP: k, ls.KEY_T_S: f"{t * 1e-9:.6f}", **timing}, t, counts=True)
        end = (n - 1) * dt
        status("plant", ls.STATUS_RUN_COMPLETE, {"steps": n}, end, counts=True)
        status("plant", "deactivated, run complete", {ls.KEY_STEP: n, ls.KEY_T_S: f"{end * 1e-9:.6f}", **timing},
               end, counts=True)
        for node in ("pmac", "dsp", "planner"):
            status(node, "deactivated", {}, end, counts=True)
        messages = sum(w.counts.values())
    return {"steps": n, "messages": messages, "record": rec}
