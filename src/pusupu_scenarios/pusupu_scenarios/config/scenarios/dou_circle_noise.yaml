# Dou's circle with Gaussian noise on the branch-6 load cell (Wen Figs. 21, 22, 27).
# Wen does not state the noise level; 5 N is about 1.5 % of the largest setpoint.
kind: robot
description: >
  Dou's circle, load cell with 5 N (1 sigma) Gaussian noise, seed 1.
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
load_cell:
  noise_std_N: 5.0
  seed: 1
