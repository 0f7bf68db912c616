# Default parameters of the branch-6 force controllers (DSP role), read by
# pusupu_force_ctrl.factory.make_force_controller. Unknown or missing keys are errors.
#
# TUNED GAINS: the paper gives no force-controller gains, so every gain below (kp/ki of
# pi; k_e_per_N, k_ec, k_p, k_i of fuzzy_pid and fofpid, k_u_Nm fixed at 1) is the
# output of one automatic procedure applied identically to all three controllers
# (pusupu_experiments/tuning.py): minimise J = (J_clean + J_noisy) / 2 with
# J_run = mean|F6 - F6ref| + mean|d tau| 2 pi / lead [N], over a noise-free and a 5 N
# load-cell-noise run of the tuning_waypoints scenario (not the Dou circle), IMC
# positions; log-space box per gain; centre start, 32 Sobol points (seed 1), then
# bounded Nelder-Mead; at most 200 candidates each; same torque limit. Reproduce with
#   ./with-venv python -m pusupu_experiments.tuning --jobs 2
# (values printed rounded to 4 significant digits; 11 min on a busy 2-core machine). Cost
# reached [N] (E6, R: means of the clean and the noisy run), re-tuned on the plant with
# rail and screw friction, the 200 Hz load-cell filter and the one-period PMAC -> DSP link
# (the shipped defaults of plant.yaml and link.yaml), the IMC model identified in the
# drive's linear range and the 121-node fuzzy surface:
#   pi        J 37.45 (E6 13.55, R 23.90), 172 candidates (frictionless plant: 31.43)
#   fuzzy_pid J 35.87 (E6 12.82, R 23.04), 200 candidates (frictionless plant: 30.38)
#   fofpid    J 33.21 (E6 18.32, R 14.89), 200 candidates (frictionless plant: 29.79)
# (pi stopped early: Nelder-Mead converged). fofpid's k_ec ended on its lower bound 1e-7
# (its D^0.75 path all but off): the integral path (k_i * k_e) carries it.
# The structural parameters (orders, band, N, b, d) are the paper's.
#
# This file is the one source of the default values: the dsp node declares every entry
# of every controller as a ROS parameter "<section>.<key>" (e.g. fofpid.k_p,
# common.torque_limit_Nm) with this value as its default (dsp_params.py); a run changes
# them with --set dsp.fofpid.k_p=... and records the values used in params.yaml and
# summary.json (gains).

common:
  # (the ball screw lead of the static feedforward is drive 6's: pusupu_plant_sim
  # drives.yaml drive.screw_lead_m, one number for drive and controller)
  feedforward_gain: 1.0     # static feedforward weight: tau_ff = gain * F_ref * lead / (2 pi); same for all
  torque_limit_Nm: 2.0      # DSP torque command clamp [N m] = 1257 N static at the slider: twice Dou's 660 N non-redundant peak, below drive 6's 5 N m (30 A); it bounds the internal force branch 6 can impose (docs/design.md §10.3)
  fuzzy_grid_points: 121    # nodes per axis of the precomputed fuzzy surface over [-1, 1]^2 (1 + a multiple of 12)

pi:
  kp_Nm_per_N: 0.01112      # tuned [N m / N]
  ki_Nm_per_Ns: 0.4362      # tuned [N m / (N s)]

fuzzy_pid:
  k_e_per_N: 0.000682       # tuned K_e [1/N]: 1466 N error reaches the universe edge
  k_ec: 2.785e-5            # tuned K_ec [s/N]
  k_u_Nm: 1.0               # K_u [N m], fixed by the tuning (it only scales K_P and K_I)
  k_p: 0.001894             # tuned K_P [-]
  k_i: 379.2                # tuned K_I [1/s]
  ec_filter_tau_s: 0.0      # low-pass on ec = de/dt [s]; 0 = none (the paper's ec)

fofpid:
  k_e_per_N: 0.002612       # tuned K_e [1/N]: 383 N error reaches the universe edge
  k_ec: 1.0e-7              # tuned K_ec [s^mu / N] (on its lower bound)
  k_u_Nm: 1.0               # K_u [N m], fixed by the tuning (it only scales K_P and K_I)
  k_p: 0.006097             # tuned K_P [-]
  k_i: 11.07                # tuned K_I [1/s^lambda]
  lambda_order: 0.1         # s^-lambda (Wen: I^-0.1)
  mu_order: 0.75            # s^mu (Wen: D^0.75)
  method: improved_oustaloup  # improved_oustaloup | oustaloup | grunwald_letnikov
  band_rad_s: [1.0e-2, 1.0e+2]  # Oustaloup band [w_b, w_h] (Wen section IV)
  n: 4                      # 2N+1 = 9 zero/pole pairs
  b: 10.0                   # improved-filter constants (Wen / Xue)
  d: 9.0
  prewarp_rad_s: 0.0        # bilinear prewarp frequency [rad/s]; 0 = plain Tustin
  gl_memory_samples: 1000   # only for method grunwald_letnikov: memory length [samples]
