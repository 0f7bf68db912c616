# Plant simulator defaults (pusupu_plant_sim.plant). SI units.
compliance:
  # Axial branch stiffness between screw nut and slider: screw ~1.3e8, nut ~5e8,
  # bearings ~4e8, load cell 1e8-5e8, link and joints a few 1e7 N/m, in series
  # about 2e7 N/m (reasoning in mechanism.py).
  stiffness_N_m: 2.0e+7
  # About 0.2 of critical damping against a 30 kg effective mass (mechanism.py).
  damping_N_s_m: 1.0e+4
encoder:
  counts_per_rev: 131072     # 17-bit motor encoder: 76 nm of slider travel per count
load_cell:
  noise_std_N: 0.0           # Gaussian noise (Wen Figs. 21, 22, 27 add it); scenarios override
  bias_N: 0.0
  resolution_N: 0.01
  seed: 1
# Sub-steps per control period: the smallest n with omega_max * dt / n <= omega_dt_max,
# omega_max the stiffest mode of the mechanism on its springs at the start pose.
omega_dt_max: 0.3
max_substeps: 50
# Internal-force limit: a measured branch force beyond this stops the drives and the run
# (docs/design.md §10.3). About 4.5 times the largest planned force on Dou's circle (660 N
# non-redundant); the drives could push 3.1 kN (5 N m through the 10 mm screw).
branch_force_limit_N: 3000.0
