# channel3 with a manoeuvre — DIGEST §14(e) "Manoeuvre" setup, converted to SI.
#
# Low-noise channel3 (s_B = 1 m/min², σ = 50 m/min, β = 0.01 /min, A = 1e-5 rad/min, T = 1 min);
# the true process noise is multiplied by 400 (std × 20) over steps 300–330, while GNSS velocity
# (1 Hz, σ 0.05 m/s) shows a level coordinated turn at 3 g. The windowed Jazwinski filter is run
# with a fixed window of 3, a fixed window of 50, and the overload-driven window that drops from
# 50 to 3 while the GNSS-derived load factor n = |a − g|/g departs from 1 (switch at |n − 1| > 0.5,
# release below 0.3, held 2 min), and as a continuous ramp.
seed: 4242
description: "channel3 manoeuvre: true q × 400 over steps 300–330, 3 g seen in GNSS velocity"
model:
  kind: channel3
  drift_markov_per_s: 1.6666666666666667e-4
runs: 100
steps: 600
dt_s: 60.0
rmse_range: [100, 600]
extra_ranges: [[300, 340], [340, 500]]
truth:
  noise_std:
    accel: 2.7777777777777778e-4 # 1 m/min²
    drift: 1.6666666666666667e-7 # 1e-5 rad/min
  measurement_std: [0.8333333333333334]
  initial_std:
    dv: 1.0
    phi: 2.0e-4
    eps: 1.6666666666666667e-7
manoeuvre:
  start_step: 300                # first step whose transition carries the extra noise
  end_step: 330                  # exclusive
  process_noise_factor: 400.0    # variance × 400
  load_factor: 3.0               # seen by GNSS (level turn, horizontal accel g·√8)
  speed_mps: 200.0
  gnss_rate_hz: 1.0
  gnss_noise_std_mps: 0.05
estimators:
  - kind: jazwinski
    window: 3
    scale: { rule: literal }
  - kind: jazwinski
    window: 50
    scale: { rule: literal }
  - kind: jazwinski              # two-level switch N = 50 → 3
    name: jazwinski_overload_switch
    scale: { rule: literal }
    overload_window:
      n_min: 3
      n_max: 50
      shape: { kind: switch, on_excess: 0.5, off_excess: 0.3 }
      hold_s: 120.0
      filter_tau_s: 2.0
  - kind: jazwinski              # continuous ramp between |n − 1| = 0.2 and 1.5
    name: jazwinski_overload_ramp
    scale: { rule: literal }
    overload_window:
      n_min: 3
      n_max: 50
      shape: { kind: ramp, lo_excess: 0.2, hi_excess: 1.5 }
      hold_s: 120.0
      filter_tau_s: 2.0
  - kind: seed_adaptive          # sliding Ĉ with the overload window
    gain_rule: known_r
    injection: whole
    memory: sliding
    overload_window: {}
  # issue 21: the thresholded q̂ (the default: 4σ in steady flight, none while the overload
  # window is shortened) with the same four windows, and the excess injection
  - kind: jazwinski
    window: 3
  - kind: jazwinski
    window: 50
  - kind: jazwinski
    name: jazwinski_thr_overload_switch
    overload_window:
      n_min: 3
      n_max: 50
      shape: { kind: switch, on_excess: 0.5, off_excess: 0.3 }
      hold_s: 120.0
      filter_tau_s: 2.0
  - kind: jazwinski
    name: jazwinski_thr_overload_ramp
    overload_window:
      n_min: 3
      n_max: 50
      shape: { kind: ramp, lo_excess: 0.2, hi_excess: 1.5 }
      hold_s: 120.0
      filter_tau_s: 2.0
  - kind: seed_adaptive
    gain_rule: known_r
    injection: excess
    memory: sliding
    overload_window: {}
  - kind: bank
  - kind: bank                   # likelihood memory from the overload window: 50 steps, 3 in manoeuvres
    overload_window: {}
