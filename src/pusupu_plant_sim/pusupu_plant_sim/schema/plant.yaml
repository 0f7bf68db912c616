# The plant node's parameters (format: pusupu_common/param_schema.py).
node: plant
reasons:
  model: a physical constant of the simulated robot, built into the model at configuration
description: simulates the mechanism, the six drives and the sensors, and steps the lockstep
parameters:
  scenario_file: shared
  control_rate_hz: shared
  config_dir: shared
  n_steps:
    type: integer
    default: 1
    unit: steps
    description: steps to run (t_0 .. t_{n-1})
    range: [1, 100000000]
    read_only: true
  command_timeout_s:
    type: double
    default: 5.0
    unit: s
    description: wall-clock wait for a command before a fault [s]
    range: [0.001, 600.0]
  load_cell_noise_std_N:
    type: double
    default: -1.0
    unit: N
    description: "load-cell noise, 1 sigma [N]; negative: the scenario's value. Takes effect from the next step."
    range: [-1.0, 1000.0]
  realtime:
    type: bool
    default: false
    description: wall-clock stepping instead of lockstep
    read_only: true
  branch_force_limit_N:
    type: double
    default: -1.0
    unit: N
    description: "internal-force limit [N]; negative: model.branch_force_limit_N's (3000 N). Beyond it the drives stop
      and the run ends."
    range: [-1.0, 1.0e+6]
    read_only: true
  status_period_s:
    type: double
    default: 0.25
    unit: s
    description: wall period of the running status (step, sim time, published counts) on /diagnostics [s]
    range: [0.01, 60.0]
    read_only: true
  clock_every_n_steps:
    type: integer
    default: 10
    unit: steps
    description: "publish /clock every n-th step (10: 100 Hz at 1 kHz) and at the last one; no node needs it
      at every step (lockstep nodes take sim time from the stamps they handle)"
    range: [1, 1000000]
    read_only: true
  record_block_steps: shared
  max_consecutive_late:
    type: integer
    default: 20
    unit: steps
    description: "real time: consecutive steps with a late command (the last one held) after which the run
      stops with a watchdog fault"
    range: [1, 1000000]
    read_only: true
  deadline_fraction:
    type: double
    default: 0.8
    unit: "-"
    description: "real time: the commands of tick k are due this fraction of a period after measurement k is
      published (the rest is the plant's integration)"
    range: [0.1, 1.0]
    read_only: true
  lockstep_rate:
    type: double
    default: 0.0
    unit: "-"
    description: "lockstep: at most this many sim seconds per wall second (1.0: real time, for watching;
      pusupu run --rate); 0: as fast as the chain runs"
    range: [0.0, 1000.0]
    read_only: true
  realtime_priority: shared
  # The plant's physical constants (the model the scenario's sections override for a run: friction,
  # load_cell, drive, ...): read-only, the same for the graph and the in-process engine.
  # model.*: mechanism, sensors, friction, integration (pusupu_plant_sim.plant); drive.*: the six
  # servo drives (Wen et al. Fig. 3, Tables I and II; pusupu_plant_sim.drive, docs/design.md §7.1).
  # Wen Table II read with both PIs as K (1 + 1/(T s)), an integral TIME (K + T/s would give the
  # current loop an integral gain of 0.0075 V/(A s), which does nothing): the current loop closes at
  # about 3.8e4 rad/s (zeta 0.76), the speed loop at about 120 rad/s, and the position loop of Table
  # II (K_P = 15 rad/s per mm) is dominated by a real pole at -28 rad/s. The inverter's voltage limit
  # is not modelled; the current REFERENCE is limited (conditional-integration anti-windup).
  model.compliance.stiffness_N_m:
    type: double
    default: 20000000.0
    unit: "N/m"
    description: "axial branch stiffness between screw nut and slider [N/m] (screw ~1.3e8, nut ~5e8, bearings ~4e8, load cell 1e8-5e8, link and joints a few 1e7 N/m, in series about 2e7 N/m: mechanism.py)"
    range: [1.0, 1000000000000.0]
    read_only: model
  model.compliance.damping_N_s_m:
    type: double
    default: 10000.0
    unit: "N s/m"
    description: "axial branch damping [N s/m] (about 0.2 of critical against a 30 kg effective mass: mechanism.py)"
    range: [0.0, 1000000000.0]
    read_only: model
  model.encoder.counts_per_rev:
    type: integer
    default: 131072
    description: "motor encoder counts per revolution (17 bits: 76 nm of slider travel per count)"
    range: [1, 1073741824]
    read_only: model
  model.load_cell.noise_std_N:
    type: double
    default: 0.0
    unit: "N"
    description: "load-cell Gaussian noise, 1 sigma [N] (Wen Figs. 21, 22, 27 add it; scenarios override)"
    range: [0.0, 1000000.0]
    read_only: model
  model.load_cell.bias_N:
    type: double
    default: 0.0
    unit: "N"
    description: "load-cell bias [N]"
    range: [-1000000.0, 1000000.0]
    read_only: model
  model.load_cell.bias_drift_N_s:
    type: double
    default: 0.0008
    unit: "N/s"
    description: "load-cell zero drift [N/s] (0.03 % of 5 kN in 1800 s, the datasheet class of S-type and column cells, OIML R60 class C3; 4 mN over a 5.5 s run)"
    range: [-1000.0, 1000.0]
    read_only: model
  model.load_cell.range_N:
    type: double
    default: 2500.0
    unit: "N"
    description: "load-cell converter range +-range_N [N]; a reading beyond it reads +-range_N and is counted (status load_cell_clipped)"
    range: [1.0e-06, 1000000000.0]
    read_only: model
  model.load_cell.bits:
    type: integer
    default: 16
    description: "load-cell converter bits over +-range_N (16: one quantum 5000 N / 65536 = 0.0763 N); 0: an ideal converter (the range still clips)"
    range: [0, 64]
    read_only: model
  model.load_cell.seed:
    type: integer
    default: 1
    description: "seed of the load-cell noise"
    range: [0, 4294967295]
    read_only: model
  model.load_cell.bandwidth_hz:
    type: double
    default: 200.0
    unit: "Hz"
    description: "strain-gauge amplifier low-pass corner [Hz] (a second-order Butterworth at 200 Hz, below the 500 Hz Nyquist limit of the DSP's 1 kHz sampling); 0: an ideal cell"
    range: [0.0, 1000000.0]
    read_only: model
  model.load_cell.filter_order:
    type: integer
    default: 2
    description: "amplifier low-pass order (1: first order, corner bandwidth_hz; 2: natural frequency bandwidth_hz)"
    range: [1, 2]
    read_only: model
  model.load_cell.damping_ratio:
    type: double
    default: 0.7071067811865476
    unit: "-"
    description: "damping ratio of the second-order amplifier low-pass (1/sqrt 2: Butterworth)"
    range: [1.0e-06, 100.0]
    read_only: model
  model.friction.enabled:
    type: bool
    default: true
    description: "friction of each branch's linear guide (rail) and ball screw, reflected onto the motor shaft (friction.py; docs/design.md \u00a77)"
    read_only: model
  model.friction.rail.coulomb_N:
    type: double
    default: 10.0
    unit: "N"
    description: "rail Coulomb friction [N] (profile rail guides: rolling coefficient 0.002-0.003 plus 2-5 N of seal drag per block; two blocks on a vertical rail, ~10 N a branch)"
    range: [0.0, 1000000.0]
    read_only: model
  model.friction.rail.breakaway_N:
    type: double
    default: 13.0
    unit: "N"
    description: "rail breakaway friction [N] (1.2-1.5 times Coulomb for lubricated steel contacts)"
    range: [0.0, 1000000.0]
    read_only: model
  model.friction.rail.viscous_N_s_m:
    type: double
    default: 50.0
    unit: "N s/m"
    description: "rail viscous friction [N s/m]"
    range: [0.0, 1000000000.0]
    read_only: model
  model.friction.screw.coulomb_Nm:
    type: double
    default: 0.15
    unit: "N m"
    description: "ball-screw Coulomb friction [N m] (preloaded 32 mm nuts: 0.1-0.3 N m drag, the bearing pair a few 0.01 N m)"
    range: [0.0, 1000000.0]
    read_only: model
  model.friction.screw.breakaway_Nm:
    type: double
    default: 0.2
    unit: "N m"
    description: "ball-screw breakaway friction [N m]"
    range: [0.0, 1000000.0]
    read_only: model
  model.friction.screw.viscous_Nm_s_rad:
    type: double
    default: 0.0001
    unit: "N m s/rad"
    description: "ball-screw viscous friction [N m s/rad]"
    range: [0.0, 1000000.0]
    read_only: model
  model.friction.stribeck_velocity_m_s:
    type: double
    default: 0.005
    unit: "m/s"
    description: "Stribeck velocity [m/s] (1e-3..1e-2 m/s for lubricated steel contacts: Armstrong-Helouvry, Dupont, Canudas de Wit 1994; Olsson et al. 1998)"
    range: [1.0e-09, 1000.0]
    read_only: model
  model.omega_dt_max:
    type: double
    default: 0.3
    unit: "-"
    description: "sub-steps per control period: the smallest n with omega_max * dt / n <= this, omega_max the stiffest mode of the mechanism on its springs at the start pose [-]"
    range: [1.0e-06, 100.0]
    read_only: model
  model.max_substeps:
    type: integer
    default: 50
    description: "the most sub-steps per control period"
    range: [1, 1000000]
    read_only: model
  model.branch_force_limit_N:
    type: double
    default: 3000.0
    unit: "N"
    description: "internal-force limit [N]: a measured branch force beyond it stops the drives and the run (docs/design.md \u00a710.3); about 4.5 times the largest planned force on Dou's circle (660 N non-redundant), the drives could push 3.1 kN"
    range: [1.0e-06, 1000000000.0]
    read_only: model
  drive.inductance_H:
    type: double
    default: 0.00027
    unit: "H"
    description: "winding inductance L [H] (Wen Table I)"
    range: [1.0e-12, 1000.0]
    read_only: model
  drive.resistance_ohm:
    type: double
    default: 13.0
    unit: "ohm"
    description: "winding resistance R [ohm] (Wen Table I)"
    range: [1.0e-12, 1000000.0]
    read_only: model
  drive.torque_constant_Nm_A:
    type: double
    default: 0.167
    unit: "N m/A"
    description: "torque constant K_e [N m/A] (Wen Table I; = back-EMF constant [V s/rad], P_n = 1)"
    range: [1.0e-12, 1000.0]
    read_only: model
  drive.inertia_kg_m2:
    type: double
    default: 0.0062
    unit: "kg m^2"
    description: "rotor + screw inertia J at the motor shaft [kg m^2] (Wen Table I)"
    range: [1.0e-12, 1000.0]
    read_only: model
  drive.inverter_time_constant_s:
    type: double
    default: 0.0001
    unit: "s"
    description: "inverter time constant tau_v [s] (Wen Table I)"
    range: [1.0e-12, 1.0]
    read_only: model
  drive.inverter_gain:
    type: double
    default: 4.43
    unit: "V/V"
    description: "inverter gain K_n [V per V of command] (Wen Table I)"
    range: [1.0e-12, 1000000.0]
    read_only: model
  drive.screw_lead_m:
    type: double
    default: 0.01
    unit: "m"
    description: "screw lead [m] (10 mm: K_s = lead/(2 pi) = 5/pi mm/rad); the controllers' feedforward and speed clamp use it too"
    range: [1.0e-09, 10.0]
    read_only: model
  drive.viscous_friction_Nm_s_rad:
    type: double
    default: 0.0
    unit: "N m s/rad"
    description: "viscous friction at the motor shaft [N m s/rad]"
    range: [0.0, 1000000.0]
    read_only: model
  drive.current_kp_V_A:
    type: double
    default: 5.98
    unit: "V/A"
    description: "current PI gain K_I [V/A] (Wen Table II: G_ACR = K_I (1 + 1/(T_I s)))"
    range: [1.0e-12, 1000000000.0]
    read_only: model
  drive.current_ti_s:
    type: double
    default: 0.0075
    unit: "s"
    description: "current PI integral time T_I [s] (Wen Table II)"
    range: [1.0e-12, 1000000.0]
    read_only: model
  drive.speed_kp_Nm_s_rad:
    type: double
    default: 1.0
    unit: "N m s/rad"
    description: "speed PI gain K_V [N m s/rad] (Wen Table II: G_ASR = K_V (1 + 1/(T_V s)))"
    range: [1.0e-12, 1000000000.0]
    read_only: model
  drive.speed_ti_s:
    type: double
    default: 5.0
    unit: "s"
    description: "speed PI integral time T_V [s] (Wen Table II; 5 s makes the loop almost proportional)"
    range: [1.0e-12, 1000000.0]
    read_only: model
  drive.current_limit_A:
    type: double
    default: 30.0
    unit: "A"
    description: "current reference limit [A] (not in the paper: 30 A = 5 N m peak = 3.1 kN at the slider; Wen's 20 N m load step needs 120 A, the single-axis scenarios lift it)"
    range: [1.0e-12, 1000000.0]
    read_only: model
  drive.speed_limit_rad_s:
    type: double
    default: 314.159
    unit: "rad/s"
    description: "speed command limit [rad/s] (3000 rpm = 0.5 m/s at the slider); the position controllers' output clamp too"
    range: [1.0e-12, 1000000.0]
    read_only: model
  drive.modes:
    type: string_array
    default: ["speed", "speed", "speed", "speed", "speed", "torque"]
    description: "operating mode per axis: axes 1-5 speed mode (commanded by pmac), axis 6 torque mode (dsp)"
    read_only: model
