# golden_bag_flight — the flight of the committed golden bag (tests/golden/dateline_outage_300s/,
# issue 22): 35° S eastbound across the date line, GNSS at 5 Hz arriving 0.3 s late (so receive
# order is not stamp order), DISS at 10 Hz, a 90-s GNSS outage with a turn inside it. The bag is
# input data, frozen: it is not regenerated when the simulator changes (tests/golden/README.md).
seed: 2212
description: "35° S across the date line, GNSS 5 Hz 0.3 s late, 90-s GNSS outage with a turn, DISS on"
start: { lat_deg: -35.0, lon_deg: 179.8, alt_m: 9000.0, heading_deg: 80.0, speed_mps: 230.0 }
segments:
  - { kind: straight, duration_s: 150.0 }
  - { kind: turn, duration_s: 60.0, bank_deg: 25.0, direction: right }
  - { kind: s_turns, duration_s: 90.0, bank_deg: 20.0, half_period_s: 50.0 }
ins_errors:
  drift_constant_rps: [-1.2e-7, 1.5e-7, 0.9e-7]
  accel_bias_mps2: [-8.0e-5, 6.0e-5]
  initial_angles_rad: [-1.5e-4, 0.8e-4, 1.5e-3]
sensors:
  gnss_velocity:
    rate_hz: 5.0
    latency_s: 0.3
    outages: [{ start_s: 160.0, end_s: 250.0 }]
