# autonomous — 1 h with no external velocity: only the INS and the gyro precession angles.
seed: 1005
description: "no GNSS, no DISS: precession angles only"
start: { lat_deg: 55.75, lon_deg: 37.62, alt_m: 9000.0, heading_deg: 90.0, speed_mps: 200.0 }
segments:
  - { kind: straight, duration_s: 3600.0 }
ins_errors:
  drift_constant_rps: [1.6667e-7, -1.0e-7, 1.2e-7]
  accel_bias_mps2: [1.0e-4, -5.0e-5]
  initial_angles_rad: [1.0e-4, -1.0e-4, 1.0e-3]
sensors:
  gnss_velocity: { enabled: false }
  diss: { enabled: false }
  pickoff: { noise_std_rad: 1.0e-6, quantum_rad: 1.0e-7 }
