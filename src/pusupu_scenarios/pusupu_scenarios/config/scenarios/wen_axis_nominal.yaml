# Wen et al. single-axis test 1 (Fig. 7): J = 6.2e-3 kg m^2, no load torque.
# One speed-mode drive (pusupu_plant_sim drives.yaml) with its position controller, no
# mechanism; run with pusupu_sim.single_axis.run_single_axis(). Keys are all required.
kind: single_axis
description: >
  Nominal axis: minimum-jerk move of the slider from 0 to 20 mm between 0.2 s and 1.2 s,
  then hold; no disturbance, nominal inertia.
duration_s: 6.0
drive_substeps: 4            # drive sub-steps per control period (0.25 ms at 1 kHz)
reference:
  kind: quintic_move         # minimum-jerk polynomial, zero speed and acceleration at both ends
  start_m: 0.0
  end_m: 0.02
  t_start_s: 0.2
  t_end_s: 1.2
drive:
  inertia_kg_m2: 0.0062      # Table I value
  # Wen's 20 N m load needs 120 A at K_e = 0.167 N m/A; the shipped 30 A limit cannot
  # hold it, so all three Wen scenarios lift the limit to 200 A (the paper's model has
  # no limit). The drive's speed limit stays as shipped.
  current_limit_A: 200.0
disturbance:
  load_torque_Nm: 0.0        # load-torque step on the motor shaft
  load_step_time_s: 2.0      # metrics are taken after this time
metrics:
  settling_band_m: 2.0e-5    # settled = |error| stays below 20 um
  steady_window_s: 0.5       # steady-state error = mean error over the last 0.5 s
