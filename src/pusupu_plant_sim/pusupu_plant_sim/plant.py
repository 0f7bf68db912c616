"""The plant: six servo drives, ball screws, branch compliances, the mechanism
and the sensors, stepped one control period at a time (no ROS).

One call of :meth:`Plant.step` is one control period of the lockstep graph
(docs/design.md §3.2): the commands computed from the measurement at t_k are held while
the plant integrates to t_k+1 in ``n_substeps`` sub-steps. A sub-step:

1. branch forces F from the compliance at the current state;
2. drives: exact ZOH step with the command and the load torque
   F * lead / (2 pi) + disturbance torque held, plus the rail and screw friction
   (``friction.py``), stick-slip safe (``kernels.drive_substep``);
3. mechanism: semi-implicit Euler step under F (see ``mechanism.py``);
4. the load cell's low-pass on F_6 (``sensors.py``).

Commands are checked before anything moves: a NaN or Inf command, or one
outside the drive's command range (speed limit; drive 6's current limit x K_e),
raises :class:`~pusupu_common.validation.InputError` and leaves the state
untouched.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from pusupu_common.config import check_keys
from pusupu_common.validation import InputError, finite, finite_array, in_range, integer, positive
from pusupu_dynamics.checks import BRANCHES, REDUNDANT_BRANCH
from pusupu_dynamics.geometry import Geometry

from . import kernels
from .drive import DriveBank, DriveParams, load_drive_config
from .friction import FrictionParams
from .mechanism import ComplianceParams, MechanismSim
from .plant_params import model_config
from .sensors import EncoderParams, LoadCell, LoadCellParams, encoder_resolution_m

N_AXES = BRANCHES
FORCE_AXIS = REDUNDANT_BRANCH      # axis 6 (index 5): torque mode (dsp)
POSITION_AXES = FORCE_AXIS         # axes 1-5 (indices 0-4): speed mode (pmac)


@dataclass(frozen=True)
class LoadTorqueStep:
    """A load torque on one motor shaft from ``time_s`` on (Wen Figs. 8-9)."""

    axis: int          # 1..6
    time_s: float
    torque_Nm: float

    def __post_init__(self):
        object.__setattr__(self, "axis", integer("load_torque_step.axis", self.axis, 1, N_AXES))
        object.__setattr__(self, "time_s", finite("load_torque_step.time_s", self.time_s))
        object.__setattr__(self, "torque_Nm", finite("load_torque_step.torque_Nm", self.torque_Nm))


@dataclass(frozen=True)
class InertiaChange:
    """The rotor + screw inertia of one axis becomes ``inertia_kg_m2`` at ``time_s``."""

    axis: int
    time_s: float
    inertia_kg_m2: float

    def __post_init__(self):
        object.__setattr__(self, "axis", integer("inertia_change.axis", self.axis, 1, N_AXES))
        object.__setattr__(self, "time_s", finite("inertia_change.time_s", self.time_s))
        object.__setattr__(self, "inertia_kg_m2", positive("inertia_change.inertia_kg_m2", self.inertia_kg_m2))


@dataclass(frozen=True)
class PlantConfig:
    """Everything the plant needs besides the geometry (defaults: the plant schema's ``model.*``)."""

    compliance: ComplianceParams = field(default_factory=ComplianceParams)
    encoder: EncoderParams = field(default_factory=EncoderParams)
    load_cell: LoadCellParams = field(default_factory=LoadCellParams)
    friction: FrictionParams = field(default_factory=FrictionParams)
    omega_dt_max: float = 0.3
    max_substeps: int = 50
    branch_force_limit_N: float = 3000.0
    branch6_connected: bool = True
    load_torque_steps: tuple[LoadTorqueStep, ...] = ()
    inertia_changes: tuple[InertiaChange, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "omega_dt_max", in_range("omega_dt_max", self.omega_dt_max, 0.0, 1.0, low_open=True))
        object.__setattr__(self, "max_substeps", integer("max_substeps", self.max_substeps, 1, 10000))
        object.__setattr__(self, "branch_force_limit_N", positive("branch_force_limit_N", self.branch_force_limit_N))


PLANT_KEYS = {"compliance", "encoder", "load_cell", "friction", "omega_dt_max", "max_substeps",
              "branch_force_limit_N"}
LOAD_CELL_KEYS = {"noise_std_N", "bias_N", "range_N", "bits", "seed", "bandwidth_hz", "filter_order",
                  "damping_ratio", "bias_drift_N_s"}


def plant_config_from_dict(data: dict, where: str = "plant model", **extra) -> PlantConfig:
    """Build a PlantConfig from a mapping like :func:`pusupu_plant_sim.plant_params.model_config`'s
    (strict keys)."""
    check_keys(data, PLANT_KEYS, where=where)
    check_keys(data["compliance"], {"stiffness_N_m", "damping_N_s_m"}, where=f"{where}: compliance")
    check_keys(data["encoder"], {"counts_per_rev"}, where=f"{where}: encoder")
    check_keys(data["load_cell"], LOAD_CELL_KEYS, where=f"{where}: load_cell")
    return PlantConfig(
        compliance=ComplianceParams(**data["compliance"]),
        encoder=EncoderParams(**data["encoder"]),
        load_cell=LoadCellParams(**data["load_cell"]),
        friction=FrictionParams.from_dict(data["friction"], where),
        omega_dt_max=data["omega_dt_max"],
        max_substeps=data["max_substeps"],
        branch_force_limit_N=data["branch_force_limit_N"],
        **extra,
    )


def default_plant_config(**extra) -> PlantConfig:
    """The plant schema's model.* defaults (:func:`pusupu_plant_sim.plant_params.model_config`)."""
    return plant_config_from_dict(model_config(), "the plant schema's model.* parameters", **extra)


class PlantMeasurement(NamedTuple):   # a named tuple: built every tick, cheaper than a dataclass
    """What the sensors report at t_k (SI units)."""

    step: int
    t_s: float
    encoder_position_m: np.ndarray   # (6,) slider units, quantised
    encoder_velocity_m_s: np.ndarray  # (6,)
    branch_force_N: np.ndarray        # (6,) true compliance forces
    load_cell_N: float                # branch 6, as the load cell reads it
    slider_position_m: np.ndarray     # (6,) true slider heights
    pose: np.ndarray                  # (6,) q
    motor_torque_Nm: np.ndarray       # (6,)
    constraint_torque_Nm: float


class Plant:
    """Drives + screws + compliance + mechanism + sensors.

    Args:
        geometry: the robot.
        q0: initial pose; the plant starts at rest there.
        control_period_s: one lockstep period.
        config: see :class:`PlantConfig`.
        initial_branch_force_6_N: the force branch 6 holds at t = 0 (the
            planner's setpoint), so the start is a static equilibrium rather
            than a transient; the other five follow from statics.
        drive_params: six DriveParams (default: the plant schema's ``drive.*``).
    """

    def __init__(self, geometry: Geometry, q0, control_period_s: float,
                 config: PlantConfig | None = None, initial_branch_force_6_N: float = 0.0,
                 drive_params: list[DriveParams] | None = None):
        self.geometry = geometry
        self.config = config or default_plant_config()
        self.dt_s = positive("control_period_s", control_period_s, "Plant")
        params, modes = load_drive_config()
        if drive_params is None:
            drive_params = [params] * N_AXES
        if len(drive_params) != N_AXES:
            raise InputError("drive_params", len(drive_params), "six DriveParams")
        expected_modes = ("speed",) * POSITION_AXES + ("torque",)
        if tuple(modes) != expected_modes:
            raise InputError("drive.modes", list(modes), f"{list(expected_modes)}")
        self.mechanism = MechanismSim(geometry, self.config.compliance, q0,
                                      lead_over_2pi=[p.screw_m_per_rad for p in drive_params],
                                      branch6_connected=self.config.branch6_connected)
        omega_max = self.mechanism.stiffest_mode_rad_s()
        n_sub = max(1, math.ceil(self.dt_s * omega_max / self.config.omega_dt_max))
        if n_sub > self.config.max_substeps:
            raise InputError("plant sub-steps per period", n_sub,
                             f"at most max_substeps = {self.config.max_substeps} "
                             f"(stiffest mode {omega_max:.0f} rad/s: lower the stiffness or the period)")
        self.n_substeps = n_sub
        self.dt_sub_s = self.dt_s / n_sub
        self.drives = DriveBank(drive_params, expected_modes, self.dt_sub_s)
        self.drives.set_friction(*self.config.friction.shaft_terms(self.mechanism.lead_over_2pi))
        # the encoders count motor turns: their slider resolution follows each drive's screw
        self._encoder_resolution_m = encoder_resolution_m(self.config.encoder,
                                                          [p.screw_lead_m for p in drive_params])
        # accepted command ranges (a rounding margin above the limits the controllers clamp to)
        self._speed_range = np.array([p.speed_limit_rad_s for p in drive_params[:POSITION_AXES]]) * (1 + 1e-9)
        force_drive = drive_params[FORCE_AXIS]
        self._torque_range = force_drive.current_limit_A * force_drive.torque_constant_Nm_A * (1 + 1e-9)
        self._geo = geometry.record
        self.load_cell = LoadCell(self.config.load_cell)
        self._cell_filtered = self.config.load_cell.filtered
        mech_rec = self.mechanism.record[0]
        mech_rec["cell_Ad"], mech_rec["cell_Bd"] = self.config.load_cell.discrete_filter(self.dt_sub_s)
        self._load_steps = sorted(self.config.load_torque_steps, key=lambda s: s.time_s)
        self._no_disturbance = np.zeros(N_AXES)   # read-only: the load torque without load steps
        self._inertia_changes = sorted(self.config.inertia_changes, key=lambda c: c.time_s)
        self._next_inertia = 0
        self.step_index = 0
        self._start_at_rest(finite("initial_branch_force_6_N", initial_branch_force_6_N, "Plant"))

    # ------------------------------------------------------------------
    def _start_at_rest(self, force6_N: float) -> None:
        mech = self.mechanism
        f6 = force6_N if self.config.branch6_connected else 0.0
        forces = mech.static_branch_forces_N(f6)
        s = mech.s_k.copy()   # at the period's start the slider heights are the exact s_k
        with np.errstate(divide="ignore", invalid="ignore"):
            deflection = np.where(mech.stiffness > 0, forces / mech.stiffness, 0.0)
        nut = s + deflection
        torques = forces * mech.lead_over_2pi
        self.drives.set_equilibrium(nut / mech.lead_over_2pi, torques)
        mech.record[0]["cell"] = (forces[FORCE_AXIS], 0.0)   # the cell's filter at rest on F_6
        self._apply_inertia_changes(0.0)

    @property
    def t_s(self) -> float:
        return self.step_index * self.dt_s

    def _disturbance_torque_Nm(self, t_s: float) -> np.ndarray:
        if not self._load_steps:
            return self._no_disturbance
        torque = np.zeros(N_AXES)
        for s in self._load_steps:
            if t_s >= s.time_s:
                torque[s.axis - 1] += s.torque_Nm
        return torque

    def _apply_inertia_changes(self, t_s: float) -> None:
        while (self._next_inertia < len(self._inertia_changes)
               and t_s >= self._inertia_changes[self._next_inertia].time_s):
            change = self._inertia_changes[self._next_inertia]
            self.drives.set_inertia(change.axis - 1, change.inertia_kg_m2)
            self._next_inertia += 1

    def set_load_cell_noise(self, noise_std_N: float) -> None:
        self.load_cell.set_noise_std(noise_std_N)

    # ------------------------------------------------------------------
    def measure(self) -> PlantMeasurement:
        """Sensor readings of the current state (t_k). Call once per period."""
        block = np.empty((kernels.MEASUREMENT_ROWS, N_AXES))   # fresh: a measurement is never rewritten
        x, screw_m_per_rad, torque_constant_Nm_A = self.drives.sensor_arguments()
        constraint_torque, cell_force = kernels.measurement(x, screw_m_per_rad, torque_constant_Nm_A,
                                                            self._encoder_resolution_m, self._cell_filtered,
                                                            self.mechanism.record, block)
        encoder, encoder_velocity, forces, slider, pose, motor_torque = block
        t_s = self.step_index * self.dt_s
        # positional, in the field order (the fields' names: PlantMeasurement)
        return PlantMeasurement(self.step_index, t_s, encoder, encoder_velocity, forces,
                                self.load_cell.read(cell_force, t_s), slider, pose, motor_torque, constraint_torque)

    def overload(self, measurement: PlantMeasurement) -> str | None:
        """The reason to stop, if a branch force exceeds ``branch_force_limit_N``.

        Redundant actuation can build internal forces the mechanism does not
        survive (the papers' stated danger): beyond the limit the drives are
        stopped, as an overload protection would.
        """
        forces = measurement.branch_force_N
        if max(map(abs, forces.tolist())) <= self.config.branch_force_limit_N:
            return None   # every tick: within the limit (NaN goes on, and passes below as before)
        i = int(np.argmax(np.abs(forces)))
        if abs(forces[i]) > self.config.branch_force_limit_N:
            return (f"branch {i + 1} force {forces[i]:.1f} N beyond the internal-force limit "
                    f"{self.config.branch_force_limit_N:g} N")
        return None

    def _checked_speed(self, speed_commands_rad_s) -> np.ndarray:
        """The speed commands as a (5,) array, or the InputError that names what is wrong."""
        speed = finite_array("pmac speed command [rad/s]", speed_commands_rad_s, (POSITION_AXES,),
                             "Plant.step")
        if speed.ndim != 1:
            raise InputError("pmac speed command shape", speed.shape, f"({POSITION_AXES},)", "Plant.step")
        # A drive's command input has a range (its analog +-10 V): beyond it is refused.
        over = np.flatnonzero(np.abs(speed) > self._speed_range)
        if over.size:
            a = int(over[0])
            raise InputError(f"pmac speed command of axis {a + 1} [rad/s]", float(speed[a]),
                             f"|command| <= {self._speed_range[a]:.6g} rad/s (the drive's speed limit)", "Plant.step")
        return speed

    def step(self, speed_commands_rad_s, torque_command_Nm) -> None:
        """Hold the commands for one control period and integrate to t_k+1."""
        speed, torque = speed_commands_rad_s, torque_command_Nm
        # fast path (every tick): a float64 (5,) array and a float; the compiled period checks
        # their range and refuses them (before anything moves) if the checks below must speak
        if not (type(speed) is np.ndarray and speed.dtype == np.float64 and speed.shape == (POSITION_AXES,)
                and type(torque) in (float, np.float64)):
            speed = self._checked_speed(speed)
            torque = finite("dsp torque command [N m]", torque, "Plant.step")
        drive = self.drives.kernel_arguments()
        # one compiled call: the sub-steps, then exact kinematics and fresh matrices at t_k+1
        # for its measurement and period
        accepted, reach = kernels.plant_period(self.n_substeps, self.dt_sub_s, speed, torque, self._speed_range,
                                               self._torque_range, self._disturbance_torque_Nm(self.t_s), *drive,
                                               self.mechanism.record, self._geo)
        if not accepted:
            self._checked_speed(speed)
            torque = finite("dsp torque command [N m]", torque, "Plant.step")
            raise InputError("dsp torque command [N m]", torque,
                             f"|command| <= {self._torque_range:.6g} N m (drive 6's current limit x K_e)", "Plant.step")
        if not math.isfinite(reach):
            raise InputError("plant state", self.mechanism.q.tolist(),
                             "finite values (the simulation diverged: sub-step too large?)", "Plant.step")
        self.step_index += 1
        if not reach > 0.0:
            self.mechanism.check_reach(reach)
        if self._next_inertia < len(self._inertia_changes):
            self._apply_inertia_changes(self.t_s)
