# Position controllers of axes 1-5 (the PMAC role; Wen Table II, eqs. 17-23, docs/design.md §8).
# Read by pusupu_position_ctrl.make_position_controller(); unknown or missing keys are errors.
# Every controller maps the slider position reference and measurement [m] to a speed
# command [rad/s at the motor] for the speed-mode drive. Its output clamp (anti-windup
# acts there) is the drive's own speed limit, read from pusupu_plant_sim drives.yaml
# (drive.speed_limit_rad_s, 3000 rpm): one number for drive and controller.
#
# This file is the one source of the gains' default values: the pmac node declares
# every entry of the controllers it can run as a ROS parameter "<controller>.<key>"
# (e.g. imc.lambda1_s) with this value as its default (pmac_params.py), and a run
# changes them with --set pmac.imc.lambda1_s=... .

three_loop:
  # G_APR = K_P. Interpretation of Table II's K_P = 15 (Wen Fig. 3 puts K_s at the
  # output, so the position loop compares slider positions in mm and commands the
  # motor speed in rad/s): K_P = 15 (rad/s) per mm of slider error. In consistent
  # units the loop gain is K_P * K_s = 15 * 5/pi = 23.9 1/s. Over the drive's speed
  # loop (drives.yaml: G_ASR = 1 N m s/rad (1 + 1/(5 s))) the closed position loop's
  # dominant pole is REAL at -28 rad/s (no overshoot, "critically damped") with the
  # fast pair at -85 +- 71j: cut-off about 0.9 * 10 pi rad/s, which is how this
  # reading reconciles Table II with the paper's zeta = 1, 10 pi rad/s design rule.
  # (K_P = 15 1/s in angle units would give a dominant pole near -16 rad/s.)
  kp_rad_s_per_mm: 15.0

imc:
  # 2-DOF IMC, eqs. 20-23: lambda1 shapes tracking (f1), lambda2 robustness (f2).
  lambda1_s: 0.008
  lambda2_s: 0.023
  # Model M(s) = K / (s (T s + 1)), speed command [rad/s] -> slider position [m], eq. 17.
  # Identified by pusupu_plant_sim.drive.identify_speed_loop() on the shipped drive
  # (least-squares first-order fit of the closed speed loop's response to a 2 rad/s
  # speed-command step, 0.3 s at 0.1 ms sub-steps; the current reference peaks at
  # 12 A of the 30 A limit, so the fit sees the linear loop): speed gain 1.00496,
  # T = 7.086 ms, K = 1.00496 * lead / (2 pi) = 1.5994e-3 m/rad. A test re-runs the
  # identification and checks these numbers. (Until this was checked the step was
  # 10 rad/s, which asks for 60 A: the clamped response gave T = 9.311 ms.)
  model_K_m_per_rad: 1.5994e-3
  model_T_s: 0.007086

imc_pid:
  # One-parameter IMC-PID of eq. 19 (cross-check), same model M. lambda = sqrt(3) *
  # lambda2 gives it the same low-frequency sensitivity (1 - f ~ lambda^2 s^2) and the
  # same integral gain 1/(K lambda^2) as the 2-DOF feedback part (1 - f2 ~ 3 lambda2^2 s^2).
  lambda_s: 0.039837
  model_K_m_per_rad: 1.5994e-3
  model_T_s: 0.007086
  # The derivative term K_D s is run as K_D s / (tau_d s + 1) so the controller is proper.
  derivative_filter_s: 0.002
