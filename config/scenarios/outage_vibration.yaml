# outage_vibration — a vibrating platform (3.2.3): the nonlinear gyroscopic moments give the systematic
# drift (3.2.6) the pick-offs do not show; 1 h with GNSS, 20 min without (GNSS velocity and fix off;
# DISS off throughout), 5 min back.
seed: 1009
description: "vibration-induced systematic drift (3.2.6), 20-min GNSS outage (3600-4800 s)"
start: { lat_deg: 55.75, lon_deg: 37.62, alt_m: 9000.0, heading_deg: 90.0, speed_mps: 200.0 }
segments:
  - { kind: straight, duration_s: 1800.0 }
  - { kind: turn, duration_s: 60.0, bank_deg: 20.0, direction: left }
  - { kind: straight, duration_s: 3240.0 }
vibration:
  omega_rps: 10.0              # vibration frequency
  moment_x_amplitude_nm: 0.08  # (β̇δ)* ∝ M_x0·M_y0: 2.0e-7 rad/s with these (7.8e-8 at 0.05 N·m)
  moment_y_amplitude_nm: 0.08
gyro: { inertia_kgm2: 1.0e-3, angular_momentum: 2.0, damping: 0.05 }   # the vibration model's gyros
ins_errors:
  drift_constant_rps: [1.6667e-7, -1.0e-7, 1.2e-7]
  drift_markov_std_rps: [1.6667e-7, 1.6667e-7, 1.6667e-7]
  accel_bias_mps2: [1.0e-4, -5.0e-5]
  initial_angles_rad: [1.0e-4, -1.0e-4, 1.0e-3]
sensors:
  diss: { enabled: false }
  gnss_velocity:
    rate_hz: 5.0
    outages: [{ start_s: 3600.0, end_s: 4800.0 }]
  gnss_fix:
    enabled: true
    outages: [{ start_s: 3600.0, end_s: 4800.0 }]
