# issue 23, item 6: a GNSS receiver whose stamps are its measurement time + 0.2 s (a fixed latency
# the stamps do not show; sensors.gnss_velocity.stamp_delay_s), through turns and S-turns, where a
# velocity 0.2 s old is metres per second off. The node's filter.gnss_velocity.delay_s: 0.2 takes
# it off again (docs/ros.md, "Known sensor delays").
seed: 2323
description: "GNSS velocity stamped 0.2 s after its measurement; turns and S-turns"
start: { lat_deg: 55.75, lon_deg: 37.62, alt_m: 6000.0, heading_deg: 0.0, speed_mps: 220.0 }
segments:
  - { kind: straight, duration_s: 120.0 }
  - { kind: turn, duration_s: 120.0, bank_deg: 30.0, direction: right }
  - { kind: straight, duration_s: 60.0 }
  - { kind: s_turns, duration_s: 300.0, bank_deg: 25.0, half_period_s: 30.0 }
ins_errors:
  drift_constant_rps: [1.6667e-7, -1.0e-7, 1.2e-7]
  drift_markov_std_rps: [1.6667e-7, 1.6667e-7, 1.6667e-7]
  accel_bias_mps2: [1.0e-4, -5.0e-5]
  accel_noise_mps2_per_rthz: [1.0e-4, 1.0e-4]
  initial_angles_rad: [1.0e-4, -1.0e-4, 1.0e-3]
sensors:
  gnss_velocity: { rate_hz: 10.0, latency_s: 0.05, stamp_delay_s: 0.2 }
  diss: { enabled: false }
