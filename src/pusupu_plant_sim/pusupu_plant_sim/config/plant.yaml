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
  # Zero drift: compact strain-gauge cells of the 5 kN class specify creep and zero drift
  # of about 0.02-0.05 % of full scale over 30 min (the datasheet class of S-type and
  # column cells, OIML R60 class C3 and similar); 0.03 % of 5 kN in 1800 s = 8e-4 N/s.
  # Over a 5.5 s run that is 4 mN: kept for honesty, negligible here.
  bias_drift_N_s: 8.0e-4
  # The DSP converts the amplifier's output: 16 bits over +-2.5 kN, one quantum
  # 2 range_N / 2^bits = 5000 N / 65536 = 0.0763 N (sensors.LoadCellParams.resolution_N).
  # A reading beyond the range reads +-range_N and is counted (the plant's status
  # load_cell_clipped). bits: 0 is an ideal converter (the range still clips).
  range_N: 2500.0
  bits: 16
  seed: 1
  # The cell's own mechanical resonance is several kHz; what limits it is the strain-gauge
  # amplifier's low-pass, which must sit below the 500 Hz Nyquist limit of the DSP's 1 kHz
  # sampling: a second-order Butterworth (damping 1/sqrt 2) at 200 Hz, the usual choice
  # among amplifiers' selectable 10 Hz..1 kHz filters. 0: an ideal cell.
  bandwidth_hz: 200.0
  filter_order: 2            # 1: first order, corner bandwidth_hz; 2: natural frequency bandwidth_hz
  damping_ratio: 0.7071067811865476
# Friction of each branch's linear guide (rail) and ball screw, reflected onto the motor
# shaft (reasoning: friction.py; docs/design.md §7). Each number may be a list of six
# (branches 1-6). Datasheet classes: profile rail guides (THK, HIWIN, Bosch Rexroth
# catalogues) have a rolling friction coefficient of 0.002-0.003 plus 2-5 N of seal drag per
# block; with two blocks on a vertical rail and little normal load, ~10 N a branch.
# Preloaded 32 mm ball-screw nuts list a preload drag torque of 0.1-0.3 N m, the fixed-end
# angular-contact bearing pair a few 0.01 N m. Breakaway 1.2-1.5 times Coulomb and a
# Stribeck velocity of 1e-3..1e-2 m/s are the usual ranges for lubricated steel contacts
# (Armstrong-Helouvry, Dupont, Canudas de Wit 1994, Automatica 30(7); Olsson et al. 1998,
# Eur. J. Control 4(3)).
friction:
  enabled: true
  rail: {coulomb_N: 10.0, breakaway_N: 13.0, viscous_N_s_m: 50.0}
  screw: {coulomb_Nm: 0.15, breakaway_Nm: 0.2, viscous_Nm_s_rad: 1.0e-4}
  stribeck_velocity_m_s: 0.005
# Sub-steps per control period: the smallest n with omega_max * dt / n <= omega_dt_max,
# omega_max the stiffest mode of the mechanism on its springs at the start pose.
omega_dt_max: 0.3
max_substeps: 50
# Internal-force limit: a measured branch force beyond this stops the drives and the run
# (docs/design.md §10.3). About 4.5 times the largest planned force on Dou's circle (660 N
# non-redundant); the drives could push 3.1 kN (5 N m through the 10 mm screw).
branch_force_limit_N: 3000.0
