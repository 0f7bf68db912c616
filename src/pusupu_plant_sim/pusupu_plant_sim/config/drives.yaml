# Servo drives of the six axes (Wen et al. Fig. 3, Table I; docs/design.md §7.1).
# Read by pusupu_plant_sim.drive.load_drive_params(); unknown or missing keys are errors.
#
# Interpretation of Wen Table II (the drive-internal loops), SI units throughout:
#   current PI  G_ACR = K_I (1 + 1/(T_I s)): current error [A] -> inverter command [V],
#               K_I = 5.98 V/A, T_I = 7.5 ms (integral time).
#   speed PI    G_ASR = K_V (1 + 1/(T_V s)): speed error [rad/s] -> torque reference [N m]
#               (current reference = torque / K_e), K_V = 1 N m s/rad, T_V = 5 s.
# Both PIs read Table II's "integral parameter" as an integral TIME, the same form for
# both (K + T/s would give the current loop an integral gain of 0.0075 V/(A s), which
# does nothing). With these readings the current loop closes at about 3.8e4 rad/s
# (zeta 0.76), the speed loop at about 120 rad/s (poles -99 +- 68j), and the position
# loop of Table II (K_P = 15 rad/s per mm of slider, see pusupu_position_ctrl) is
# dominated by a real pole at -28 rad/s = 0.9 * 10 pi: no overshoot, cut-off close to
# the paper's 10 pi rad/s. T_V = 5 s makes the speed loop almost proportional.
#
# K_e: P_n = 1, SI, so the torque constant [N m/A] equals the back-EMF constant [V s/rad].
# The inverter's voltage limit is not modelled (the current loop stays linear); the
# current REFERENCE is limited (speed PI output clamp, with conditional-integration
# anti-windup) and so is the speed command.

drive:
  inductance_H: 0.00027            # L, Table I
  resistance_ohm: 13.0             # R, Table I
  torque_constant_Nm_A: 0.167      # K_e, Table I (= back-EMF constant, V s/rad)
  inertia_kg_m2: 0.0062            # J, rotor + screw at the motor shaft, Table I
  inverter_time_constant_s: 0.0001 # tau_v, Table I
  inverter_gain: 4.43              # K_n, Table I (V per V of command)
  screw_lead_m: 0.01               # 10 mm lead: K_s = lead/(2 pi) = 5/pi mm/rad
  viscous_friction_Nm_s_rad: 0.0   # optional viscous friction at the motor shaft
  current_kp_V_A: 5.98             # K_I, Table II
  current_ti_s: 0.0075             # T_I, Table II
  speed_kp_Nm_s_rad: 1.0           # K_V, Table II
  speed_ti_s: 5.0                  # T_V, Table II
  # Limits (not in the paper). 30 A = 5 N m peak torque = 3.1 kN at the slider, ample
  # for the robot's branch forces (Dou: peaks of 660 N = 1.05 N m); at 13 ohm it needs
  # 390 V, a usual DC bus. Wen's 20 N m load step needs 120 A: the single-axis
  # scenarios lift this limit explicitly (see pusupu_bringup scenarios).
  current_limit_A: 30.0
  speed_limit_rad_s: 314.159       # 3000 rpm = 0.5 m/s at the slider

# Operating mode per axis: axes 1-5 speed mode (commanded by pmac), axis 6 torque mode (dsp).
modes: [speed, speed, speed, speed, speed, torque]
