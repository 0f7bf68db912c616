# Default parameters of the branch-6 force controllers (DSP role), read by
# pusupu_force_ctrl.factory.make_force_controller. Unknown or missing keys are errors.
#
# PLACEHOLDER GAINS: every gain below (kp/ki of pi; k_e_per_N, k_ec, k_u_Nm, k_p,
# k_i of fuzzy_pid and fofpid) is an untuned starting value. The paper gives no
# force-controller gains; they are to be replaced by the output of the common,
# automatic tuning procedure (issue 4 item 4), together with the command that
# reproduces them. The structural parameters (orders, band, N, b, d) are the paper's.

common:
  lead_m: 0.01              # ball screw lead [m/rev] (DESIGN 4.3: 10 mm)
  feedforward_gain: 1.0     # static feedforward weight: tau_ff = gain * F_ref * lead / (2 pi); same for all
  torque_limit_Nm: 2.0      # PLACEHOLDER: symmetric torque command limit of drive 6 [N m] (about 1257 N static)
  fuzzy_grid_points: 61     # nodes per axis of the precomputed fuzzy surface over [-1, 1]^2

pi:
  kp_Nm_per_N: 5.0e-4       # PLACEHOLDER [N m / N]
  ki_Nm_per_Ns: 5.0e-3      # PLACEHOLDER [N m / (N s)]

fuzzy_pid:
  k_e_per_N: 0.01           # PLACEHOLDER K_e [1/N]: 100 N error reaches the universe edge
  k_ec: 5.0e-4              # PLACEHOLDER K_ec [s/N]
  k_u_Nm: 0.5               # PLACEHOLDER K_u [N m]
  k_p: 0.2                  # PLACEHOLDER K_P [-]
  k_i: 2.0                  # PLACEHOLDER K_I [1/s]
  ec_filter_tau_s: 0.0      # low-pass on ec = de/dt [s]; 0 = none (the paper's ec)

fofpid:
  k_e_per_N: 0.01           # PLACEHOLDER K_e [1/N]
  k_ec: 5.0e-3              # PLACEHOLDER K_ec [s^mu / N]
  k_u_Nm: 0.5               # PLACEHOLDER K_u [N m]
  k_p: 0.2                  # PLACEHOLDER K_P [-]
  k_i: 2.0                  # PLACEHOLDER K_I [1/s^lambda]
  lambda_order: 0.1         # s^-lambda (Wen: I^-0.1)
  mu_order: 0.75            # s^mu (Wen: D^0.75)
  method: improved_oustaloup  # improved_oustaloup | oustaloup | grunwald_letnikov
  band_rad_s: [1.0e-2, 1.0e+2]  # Oustaloup band [w_b, w_h] (Wen section IV)
  n: 4                      # 2N+1 = 9 zero/pole pairs
  b: 10.0                   # improved-filter constants (Wen / Xue)
  d: 9.0
  prewarp_rad_s: null       # bilinear prewarp frequency [rad/s]; null = plain Tustin
  gl_memory_samples: 1000   # only for method grunwald_letnikov: memory length [samples]
