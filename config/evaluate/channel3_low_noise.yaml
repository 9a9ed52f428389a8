# channel3 (1.3.5), low process noise — DIGEST §14(e) setup, converted to SI.
#
# Seed values (metres, minutes): T = 1 min, drift Markov β = 0.01 /min, drift RMS A = 1e-5 rad/min,
# measurement noise σ = 50 m/min (R = 2500), accelerometer noise s_B = 1 m/min².
#   1 m/min  = 1/60 m/s        1 m/min² = 1/3600 m/s²       1 rad/min = 1/60 rad/s
# Initial std: δV 60 m/min (1 m/s), φ 2e-4 rad, ε 1e-5 rad/min (the I-11 magnitudes).
# Every key: see src/evaluate/config.rs (defaults in parentheses below).
seed: 12345                      # Monte-Carlo seed; same seed → same bytes
description: "channel3, low process noise (s_B = 1 m/min²)"
model:
  kind: channel3
  drift_markov_per_s: 1.6666666666666667e-4   # β = 0.01 /min
  # gravity_mps2 (9.81), earth_radius_m (6.371e6)
runs: 100                        # (100)
steps: 600                       # (600) measurements per run
dt_s: 60.0                       # (60) T = 1 min
discretisation: exact            # (exact) | taylor4 | first_order — filters
truth_discretisation: exact      # (exact) — truth
rmse_range: [100, 600]           # ([100, 600]) inclusive
truth:
  noise_std:
    accel: 2.7777777777777778e-4 # s_B = 1 m/min² in m/s²
    drift: 1.6666666666666667e-7 # A = 1e-5 rad/min in rad/s (stationary RMS of the drift)
  measurement_std: [0.8333333333333334]   # σ = 50 m/min in m/s
  initial_std:
    dv: 1.0                      # m/s
    phi: 2.0e-4                  # rad
    eps: 1.6666666666666667e-7   # rad/s
# oracle_kf (true Q, R), kf_q0.01 and kf_q100 are always added.
estimators:
  - kind: seed_adaptive          # (3.1.30)+(3.1.32), known R
    gain_rule: known_r
    injection: whole             # as printed (the default with known R is `excess`, issue 21)
    memory: growing
  - kind: seed_adaptive          # (3.1.30)+(3.1.32), known R, sliding Ĉ
    gain_rule: known_r
    injection: whole
    memory: sliding
    window: 50
  - kind: seed_adaptive          # (3.1.30)+(3.1.31): neither Q nor R, as printed
    gain_rule: literal
    memory: growing
  - kind: jazwinski              # (3.1.40)–(3.1.41) single step, as printed
    window: 1
    scale: { rule: literal }
  - kind: jazwinski
    window: 10
    scale: { rule: literal }
  - kind: jazwinski
    window: 50
    scale: { rule: literal }
  # issue 21: the conditioned estimators (the pipeline's defaults). `excess` is given the true Q
  # as its model noise; the thresholded Jazwinski moves from its prior scale only on significant
  # innovations, so it is shown with the true scale and with priors 100× off either way.
  - kind: seed_adaptive
    gain_rule: known_r
    injection: excess
    memory: sliding
    window: 50
  - kind: jazwinski
    window: 50
  - kind: jazwinski
    name: jazwinski_thr_w50_prior0.01
    window: 50
    scale: { prior: 0.01 }
  - kind: jazwinski
    name: jazwinski_thr_w50_prior100
    window: 50
    scale: { prior: 100.0 }
  - kind: bank                   # noise-agnostic: learns Q and R
  - kind: bank                   # knows R, learns Q
    bank: { learn_r: false }
