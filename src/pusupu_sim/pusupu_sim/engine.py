"""The in-process engine: planner, PMAC role, DSP role and plant wired in the
lockstep order of the ROS graph (docs/design.md §3.2), without ROS.

One tick k:

1. the plant reports its measurement at t_k;
2. the PMAC role (axes 1-5) computes speed commands from the planner's slider
   references at t_k and the encoder readings;
3. the DSP role (axis 6) computes the torque command from the planner's force
   setpoint of branch 6 at t_k and the load-cell reading;
4. the plant holds both commands and integrates to t_k+1.

The roles' work per tick is :class:`pusupu_position_ctrl.role.PmacRole` and
:class:`pusupu_force_ctrl.role.DspRole`, which the pmac and dsp nodes call too, on
the same float64 values in the same order, so a graph run can be checked against
:func:`run_in_process` sample for sample.
"""

from __future__ import annotations

import time

import numpy as np

from pusupu_common.contract import REDUNDANT_BRANCH
from pusupu_common.validation import InputError
from pusupu_dynamics.planner import SetpointTable, plan_setpoints
from pusupu_force_ctrl import make_force_controller
from pusupu_force_ctrl.role import DspRole
from pusupu_plant_sim.scenario_spec import start_plant
from pusupu_position_ctrl import make_position_controller
from pusupu_position_ctrl.following_error import FollowingErrorLimits, FollowingErrorMonitor
from pusupu_position_ctrl.role import PmacRole

from pusupu_force_ctrl import dsp_params
from pusupu_position_ctrl import pmac_params

from pusupu_analysis.run_record import POSITION_AXES, RunRecord
from pusupu_scenarios.scenario import RobotScenario


def plan_scenario(scenario: RobotScenario) -> SetpointTable:
    """The planner's setpoint table of a scenario (what the planner node streams)."""
    return plan_setpoints(scenario.geometry, scenario.trajectory, scenario.control_period_s, scenario.duration_s,
                          method=scenario.distribution, redundant=scenario.redundant)


def build_components(scenario: RobotScenario, position_controller: str, force_controller: str,
                     load_cell_noise_std_N: float | None = None,
                     force_controller_overrides: dict | None = None, table: SetpointTable | None = None,
                     controller_params: dict | None = None):
    """Planner table, PMAC role, DSP role and plant for a scenario.

    ``controller_params``: ``{"pmac": {param: value}, "dsp": {param: value}}``, gain
    parameters of the two controller nodes (``pusupu simulate/run --set pmac.imc.lambda1_s=..``;
    missing ones: their defaults) and pmac's following-error limits: the controllers and
    the limits are built from them as the nodes build theirs. ``force_controller_overrides`` are passed to
    :func:`pusupu_force_ctrl.make_force_controller` on top (e.g. candidate gains of a tuner).
    ``table``: the scenario's :func:`plan_scenario`, when the caller has it already (the
    planner is deterministic, so a run that plans again gets the same table).
    """
    dt = scenario.control_period_s
    if table is None:
        table = plan_scenario(scenario)
    plant = start_plant(scenario.geometry, scenario.trajectory, scenario.distribution, scenario.plant_config,
                        dt, load_cell_noise_std_N)
    cp = controller_params or {}
    pos_gains = pmac_params.controller_overrides(position_controller, cp.get("pmac", {}))
    force_gains = dict(dsp_params.controller_overrides(force_controller, cp.get("dsp", {})),
                       **(force_controller_overrides or {}))
    pmac = PmacRole(make_position_controller(position_controller, dt, n_axes=POSITION_AXES, overrides=pos_gains),
                    FollowingErrorMonitor(FollowingErrorLimits.from_params(cp.get("pmac", {}))))
    dsp = DspRole(make_force_controller(force_controller, dt, overrides=force_gains), scenario.redundant,
                  scenario.link)
    return table, pmac, dsp, plant


def steps_until(scenario: RobotScenario, table: SetpointTable, duration_s: float | None, where: str) -> int:
    """The steps of a run of ``table`` cut at ``duration_s`` [s]: the ticks t_k <=
    ``duration_s`` (None: every step). ``duration_s`` must be in (0, the scenario's
    duration] (InputError naming ``where`` otherwise)."""
    if duration_s is None:
        return table.n_steps
    if not 0.0 < duration_s <= scenario.duration_s + 1e-9:
        raise InputError("duration_s", duration_s, f"in (0, {scenario.duration_s:g}] s (the scenario's duration)",
                         where)
    return min(table.n_steps, int(np.searchsorted(table.t_s, duration_s + 1e-9)))


def run_in_process(scenario: RobotScenario, position_controller: str, force_controller: str,
                   load_cell_noise_std_N: float | None = None,
                   force_controller_overrides: dict | None = None,
                   duration_s: float | None = None, table: SetpointTable | None = None,
                   controller_params: dict | None = None) -> RunRecord:
    """Run a robot scenario in this process and return every signal.

    ``force_controller_overrides``, ``table``, ``controller_params``: see :func:`build_components`. ``duration_s``
    (if given, in (0, the scenario's duration]) runs only the first part of the
    scenario, a short slice for smoke tests: the setpoints are planned for the
    whole scenario and the record ends at the last tick <= ``duration_s``.
    """
    table, pmac, dsp, plant = build_components(scenario, position_controller, force_controller,
                                               load_cell_noise_std_N, force_controller_overrides, table,
                                               controller_params)
    n = steps_until(scenario, table, duration_s, "run_in_process")
    rec = {name: np.empty(shape) for name, shape in (
        ("encoder_position_m", (n, 6)), ("slider_position_m", (n, 6)), ("branch_force_N", (n, 6)),
        ("load_cell_N", (n,)), ("speed_command_rad_s", (n, POSITION_AXES)), ("torque_command_Nm", (n,)),
        ("pose", (n, 6)), ("motor_torque_Nm", (n, 6)), ("constraint_torque_Nm", (n,)))}
    # the hot loop reads locals: the record's arrays, the setpoints and the roles' methods
    (rec_encoder, rec_slider, rec_force, rec_cell, rec_speed, rec_torque, rec_pose, rec_motor_torque,
     rec_constraint) = rec.values()
    slider_refs = table.slider_position_m[:, :POSITION_AXES]
    force_refs_6 = table.branch_force_N[:, REDUNDANT_BRANCH].tolist()     # Python floats, the values float() gives
    measure, pmac_step, dsp_step, overload, plant_step = plant.measure, pmac.step, dsp.step, plant.overload, plant.step
    fault = None
    start = time.perf_counter()
    for k in range(n):
        meas = measure()
        tick = pmac_step(slider_refs[k], meas.encoder_position_m[:POSITION_AXES])
        if tick.speed_rad_s is None:
            # As a PMAC does: zero the outputs, disable the amplifiers, abort the motion.
            fault = {"step": k, "t_s": float(table.t_s[k]), "node": "pmac", "reason": tick.status.message}
            speed, torque = np.zeros(POSITION_AXES), 0.0
        else:
            speed = tick.speed_rad_s
            torque = dsp_step(force_refs_6[k], meas.load_cell_N)
        rec_encoder[k] = meas.encoder_position_m
        rec_slider[k] = meas.slider_position_m
        rec_force[k] = meas.branch_force_N
        rec_cell[k] = meas.load_cell_N
        rec_speed[k] = speed
        rec_torque[k] = torque
        rec_pose[k] = meas.pose
        rec_motor_torque[k] = meas.motor_torque_Nm
        rec_constraint[k] = meas.constraint_torque_Nm
        if fault is None:
            reason = overload(meas)
            if reason is not None:
                fault = {"step": k, "t_s": float(table.t_s[k]), "node": "plant", "reason": reason}
        if fault is not None:
            n = k + 1
            rec = {name: value[:n] for name, value in rec.items()}
            break
        if k < n - 1:
            plant_step(speed, torque)
    wall = time.perf_counter() - start
    return RunRecord(t_s=table.t_s[:n], slider_reference_m=table.slider_position_m[:n],
                     branch_force_reference_N=table.branch_force_N[:n], wall_time_s=wall,
                     meta={"n_substeps": plant.n_substeps, "dt_sub_s": plant.dt_sub_s,
                           "load_cell_clipped": plant.load_cell.clipped_readings,
                           "link": scenario.link.report(scenario.control_period_s),
                           "following_error": pmac.monitor.worst.level, "fault": fault}, **rec)
