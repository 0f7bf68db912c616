# The tuning trajectory of the force controllers (issue 4): NOT the Dou circle, so the
# gains are not fitted to the evaluation. A rest-to-rest tour through four poses with
# translation and tilt, quintic between waypoints, at speeds like the circle's.
kind: robot
description: >
  Tuning tour: x/y moves of 60-80 mm, a 20 mm heave and tilts of 2 degrees,
  rest to rest between waypoints.
control_rate_hz: 1000
settle_s: 0.2
geometry: default
trajectory:
  type: waypoints
  times_s: [0.0, 0.8, 1.6, 2.4, 3.2]
  poses:
    - [0.0,   0.0,  0.30, 0.0,    0.0,    0.0]
    - [0.07,  0.03, 0.30, 0.0,    0.035,  0.0]
    - [0.0,   0.08, 0.32, -0.035, 0.0,    0.0]
    - [-0.06, 0.0,  0.30, 0.0,    -0.035, 0.0]
    - [0.0,   0.0,  0.30, 0.0,    0.0,    0.0]
distribution: wls
redundant: true
