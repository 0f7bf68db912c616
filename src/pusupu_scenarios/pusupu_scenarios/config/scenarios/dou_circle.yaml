# The default scenario: Dou et al.'s numerical example (Dou 3.2) on the whole robot.
kind: robot
description: >
  The platform centre traces a 200 mm diameter circle in the XY plane at the home
  height, starting and stopping at 250 mm/s^2 with a mean speed of 125 mm/s (cruise
  about 140.8 mm/s), no external load; branches 1-5 position controlled, branch 6
  force controlled to the WLS-distributed setpoint.
control_rate_hz: 1000
settle_s: 0.3
geometry: default
trajectory:
  type: dou_circle
  diameter_m: 0.2
  acceleration_m_s2: 0.25
  mean_speed_m_s: 0.125
distribution: wls
redundant: true
