# The dsp node's parameters (format: pusupu_common/param_schema.py).
#
# Besides the node's own settings, every entry of config/force_controllers.yaml is a
# parameter <section>.<key> (fofpid.k_p, common.torque_limit_Nm, ...) whose default is that
# file's (default_from: the cores and the in-process engine read the same file); this
# schema adds the description, the range and whether it may change while running. While
# running, only the integral-type and proportional-type weights may change (pi.kp_Nm_per_N,
# pi.ki_Nm_per_Ns, fuzzy_pid.k_p, fuzzy_pid.k_i, fofpid.k_i; applied bumplessly,
# ForceController.retune, and only those of the controller that runs); the others shape a
# filter, the fuzzy surface or the comparison and are read-only, the reason in their description.
node: dsp
description: the DSP's force loop of branch 6 (PI, fuzzy PID or fractional-order fuzzy PID) and the PMAC -> DSP setpoint link
reasons:
  scaling: "a scaling factor of the fuzzy surface's inputs or output (the surface is fixed)"
  surface: the fuzzy surface is precomputed at configuration
  filter: "the fractional operators' filters are built at configuration"
  compare: the same for every controller compared
  fofpid_p: "its step could not be taken up by the fractional integral, whose state can be rescaled but not offset"
  filter_order: "a filter order: the fractional operators' filters are built at configuration"
  coefficients: "a filter's coefficients are set at configuration"
parameters:
  controller:
    type: string
    default: fofpid
    description: force controller of branch 6
    choices: [pi, fuzzy_pid, fofpid]    # pusupu_force_ctrl.factory.CONTROLLERS
    read_only: true
  redundant:
    type: bool
    default: true
    description: "false: branch 6 disconnected, zero torque"
    read_only: true
  link_delay_s:
    type: double
    default: 0.0
    unit: s
    description: "PMAC -> DSP setpoint link: transport delay [s] (the scenario's link.delay_s), applied in the nearest whole number of control periods (the rounding is logged at configuration)"
    range: [0.0, 600.0]                 # pusupu_force_ctrl.role.MAX_DELAY_S
    read_only: true
  setpoint_hold_periods:
    type: integer
    default: 1
    unit: periods
    description: "PMAC -> DSP setpoint link: a new setpoint every n control periods (control rate / the scenario's link.setpoint_rate_hz)"
    range: [1, 1000000]
    read_only: true
  controller_role: shared
  common.feedforward_gain:
    type: double
    default_from: force_controllers.yaml
    unit: "-"
    description: "weight of the static feedforward F_ref lead / (2 pi) (1 full, 0 off)"
    range: [0.0, 10.0]
    read_only: compare
  common.torque_limit_Nm:
    type: double
    default_from: force_controllers.yaml
    unit: N m
    description: "torque command clamp [N m] (anti-windup acts here)"
    range: [1.0e-9, 1.0e+6]
    read_only: compare
  common.fuzzy_grid_points:
    type: integer
    default_from: force_controllers.yaml
    description: nodes per axis of the precomputed fuzzy surface (1 + a multiple of 12)
    range: [13, 100000]
    read_only: surface
  pi.kp_Nm_per_N:
    type: double
    default_from: force_controllers.yaml
    unit: N m / N
    description: "PI proportional gain [N m / N]"
    range: [0.0, 1.0e+6]
  pi.ki_Nm_per_Ns:
    type: double
    default_from: force_controllers.yaml
    unit: N m / (N s)
    description: "PI integral gain [N m / (N s)] (> 0 to change it while running)"
    range: [0.0, 1.0e+6]
  fuzzy_pid.k_e_per_N:
    type: double
    default_from: force_controllers.yaml
    unit: 1/N
    description: "K_e, error scaling [1/N]"
    range: [1.0e-12, 1.0e+6]
    read_only: scaling
  fuzzy_pid.k_ec:
    type: double
    default_from: force_controllers.yaml
    unit: s/N
    description: "K_ec, error-rate scaling [s/N]"
    range: [0.0, 1.0e+6]
    read_only: scaling
  fuzzy_pid.k_u_Nm:
    type: double
    default_from: force_controllers.yaml
    unit: N m
    description: "K_u, output scaling [N m]"
    range: [1.0e-12, 1.0e+6]
    read_only: scaling
  fuzzy_pid.k_p:
    type: double
    default_from: force_controllers.yaml
    unit: "-"
    description: "K_P, weight of du in the command [-]"
    range: [0.0, 1.0e+6]
  fuzzy_pid.k_i:
    type: double
    default_from: force_controllers.yaml
    unit: 1/s
    description: "K_I, weight of the integral of du [1/s] (> 0 to change it while running)"
    range: [0.0, 1.0e+6]
  fuzzy_pid.ec_filter_tau_s:
    type: double
    default_from: force_controllers.yaml
    unit: s
    description: "low-pass time constant on ec = de/dt [s]; 0: none"
    range: [0.0, 1.0e+6]
    read_only: coefficients
  fofpid.k_e_per_N:
    type: double
    default_from: force_controllers.yaml
    unit: 1/N
    description: "K_e, error scaling [1/N]"
    range: [1.0e-12, 1.0e+6]
    read_only: scaling
  fofpid.k_ec:
    type: double
    default_from: force_controllers.yaml
    unit: s^mu/N
    description: "K_ec, error-rate scaling [s^mu/N]"
    range: [0.0, 1.0e+6]
    read_only: scaling
  fofpid.k_u_Nm:
    type: double
    default_from: force_controllers.yaml
    unit: N m
    description: "K_u, output scaling [N m]"
    range: [1.0e-12, 1.0e+6]
    read_only: scaling
  fofpid.k_p:
    type: double
    default_from: force_controllers.yaml
    unit: "-"
    description: "K_P, weight of du in the command [-]"
    range: [0.0, 1.0e+6]
    read_only: fofpid_p
  fofpid.k_i:
    type: double
    default_from: force_controllers.yaml
    unit: 1/s^lambda
    description: "K_I, weight of the integral of du [1/s^lambda] (> 0 to change it while running)"
    range: [0.0, 1.0e+6]
  fofpid.lambda_order:
    type: double
    default_from: force_controllers.yaml
    unit: "-"
    description: "order lambda of the fractional integral s^-lambda, in (0, 1)"
    range: [0.0, 1.0]
    read_only: filter_order
  fofpid.mu_order:
    type: double
    default_from: force_controllers.yaml
    unit: "-"
    description: "order mu of the fractional derivative s^mu, in (0, 1)"
    range: [0.0, 1.0]
    read_only: filter_order
  fofpid.method:
    type: string
    default_from: force_controllers.yaml
    description: approximation of the fractional operators
    choices: [improved_oustaloup, oustaloup, grunwald_letnikov]
    read_only: filter
  fofpid.band_rad_s:
    type: double_array
    default_from: force_controllers.yaml
    unit: rad/s
    description: "Oustaloup band [w_b, w_h] [rad/s]"
    range: [1.0e-9, 1.0e+6]
    length: 2
    read_only: filter
  fofpid.n:
    type: integer
    default_from: force_controllers.yaml
    description: Oustaloup order N (2N+1 zero/pole pairs)
    range: [1, 100]
    read_only: filter
  fofpid.b:
    type: double
    default_from: force_controllers.yaml
    unit: "-"
    description: improved Oustaloup filter constant b
    range: [1.0e-9, 1.0e+6]
    read_only: filter
  fofpid.d:
    type: double
    default_from: force_controllers.yaml
    unit: "-"
    description: improved Oustaloup filter constant d
    range: [1.0e-9, 1.0e+6]
    read_only: filter
  fofpid.prewarp_rad_s:
    type: double
    default_from: force_controllers.yaml
    unit: rad/s
    description: "bilinear prewarp frequency [rad/s]; 0: plain Tustin"
    range: [0.0, 1.0e+6]
    read_only: filter
  fofpid.gl_memory_samples:
    type: integer
    default_from: force_controllers.yaml
    unit: samples
    description: "memory length of the Grunwald-Letnikov operators [samples] (method grunwald_letnikov)"
    range: [1, 10000000]
    read_only: filter
