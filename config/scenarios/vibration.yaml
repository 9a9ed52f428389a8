# vibration — 10 min of cruise on a platform shaken by harmonic moments (3.2.3): the nonlinear
# gyroscopic moments give the systematic drift of (3.2.6) (7.8e-8 rad/s with these defaults).
seed: 1006
description: "platform vibration: systematic drift (3.2.6)"
start: { lat_deg: 55.75, lon_deg: 37.62, alt_m: 9000.0, heading_deg: 90.0, speed_mps: 200.0 }
segments:
  - { kind: straight, duration_s: 600.0 }
vibration:
  omega_rps: 10.0              # vibration frequency
  moment_x_amplitude_nm: 0.05
  moment_y_amplitude_nm: 0.05
sensors:
  gnss_velocity: { rate_hz: 5.0 }
gyro: { inertia_kgm2: 1.0e-3, angular_momentum: 2.0, damping: 0.05 }   # the vibration model's gyros
