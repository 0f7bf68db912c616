# The pmac node's parameters (format: pusupu_common/param_schema.py).
#
# Besides the node's own settings, every entry of config/position_controllers.yaml of the
# controllers the node can run is a parameter <controller>.<key> (imc.lambda1_s, ...)
# whose default is that file's (default_from: the cores and the in-process engine read
# the same file); this schema adds the description, the range and the read-only reason.
# All are fixed while running: each shapes the discretized controller and filter built at
# configuration. The following-error limits are parameters of the node too.
node: pmac
description: the PMAC's position loops of axes 1-5 (three-loop baseline or 2-DOF IMC) and their following-error limits
reasons:
  discrete: the discrete controller and its filters are computed from it at configuration
  baseline: a P gain of the three-loop baseline, held for the whole run as in Wen Table II
  limits: the limits of the PMAC's following-error check, set up at configuration
parameters:
  controller:
    type: string
    default: imc
    description: position controller of axes 1-5
    choices: [three_loop, imc]          # pmac_params.NODE_CONTROLLERS (imc_pid is a cross-check of the core only)
    read_only: true
  inject_nan_at_step:
    type: integer
    default: -1
    unit: steps
    description: "TEST ONLY (fault injection): publish a NaN speed command for axis 1 at this step; -1: never"
    range: [-1, 100000000]
    read_only: true
  inject_stall_at_step:
    type: integer
    default: -1
    unit: steps
    description: "TEST ONLY (fault injection): stall 0.2 s of wall time before the command of this step (a
      late controller); -1: never"
    range: [-1, 100000000]
    read_only: true
  controller_role: shared
  three_loop.kp_rad_s_per_mm:
    type: double
    default_from: position_controllers.yaml
    unit: rad/(s mm)
    description: G_APR = K_P, position-loop gain [(rad/s) per mm of slider error]
    range: [1.0e-12, 1.0e+6]
    read_only: baseline
  imc.lambda1_s:
    type: double
    default_from: position_controllers.yaml
    unit: s
    description: 2-DOF IMC tracking filter f1 time constant lambda1 [s]
    range: [1.0e-12, 1.0e+6]
    read_only: discrete
  imc.lambda2_s:
    type: double
    default_from: position_controllers.yaml
    unit: s
    description: 2-DOF IMC robustness filter f2 time constant lambda2 [s]
    range: [1.0e-12, 1.0e+6]
    read_only: discrete
  imc.model_K_m_per_rad:
    type: double
    default_from: position_controllers.yaml
    unit: m/rad
    description: "IMC model M(s) = K / (s (T s + 1)): gain K [m/rad]"
    range: [1.0e-12, 1.0e+6]
    read_only: discrete
  imc.model_T_s:
    type: double
    default_from: position_controllers.yaml
    unit: s
    description: "IMC model M(s) = K / (s (T s + 1)): time constant T [s]"
    range: [1.0e-12, 1.0e+6]
    read_only: discrete
  # On |reference - encoder| of the slider. The three-loop baseline lags by about 3.1 mm on
  # Dou's circle and IMC by 0.3 mm, so a 5 mm warning flags real trouble and a 20 mm fatal
  # limit (a PMAC's Ixx11) stops a runaway axis long before the 0.15 m stroke ends.
  following_error.warning_m:
    type: double
    default: 0.005
    unit: m
    description: following-error warning limit of axes 1-5 (a PMAC's Ixx12) [m]
    range: [1.0e-9, 1.0]
    read_only: limits
  following_error.fatal_m:
    type: double
    default: 0.020
    unit: m
    description: "following-error fatal limit of axes 1-5 (a PMAC's Ixx11; beyond it the run stops), at least
      the warning limit [m]"
    range: [1.0e-9, 1.0]
    read_only: limits
