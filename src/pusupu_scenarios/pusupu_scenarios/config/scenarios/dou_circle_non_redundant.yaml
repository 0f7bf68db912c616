# Dou's circle on the non-redundant robot: branch 6 disconnected (carries no force),
# setpoints from the non-redundant distribution. Compare its peak branch forces with
# dou_circle's (Dou: 660 N -> 350 N numerically, 700 N -> 380 N on the rig).
kind: robot
description: >
  Dou's circle with branch 6 disconnected: five position-controlled branches carry
  the whole load.
control_rate_hz: 1000
settle_s: 0.3
geometry: default
trajectory:
  type: dou_circle
  diameter_m: 0.2
  acceleration_m_s2: 0.25
  mean_speed_m_s: 0.125
distribution: non_redundant
redundant: false
