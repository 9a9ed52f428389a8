# platform8 as the seed's discrete (1.3.4), S-manoeuvre at 55.75° N — z = [δVx, δVy] (INS − external velocity).
#
# T = 1 min; accelerometer noise s_B = 1 m/min² per axis, measurement σ = 50 m/min per axis;
# gyro drifts are random constants (μ = 0, no driving noise) with initial std 1e-5 rad/min;
# initial std as in DIGEST §14(d)'s nominal scaling [60 m/min, 60 m/min, 2e-4, 2e-4, 1e-3 rad,
# 1e-5 rad/min ×3]. The model is the seed's discrete (1.3.4): platform angular rates dropped
# (with the Earth-rate coupling of (1.3.3) εz becomes weakly observable: docs/estimation.md).
# Expected: the time-varying acceleration makes all eight states observable (DIGEST §11.4: rank 8/8)
# — every state std halves within 600 steps (the azimuth drift ez last, after hours).
seed: 2010
description: "platform8, S-manoeuvre a_y = ±0.1 g switching every 10 min, 200 m/s east at 55.75° N"
model:
  kind: platform8
  drift_markov_per_s: 0.0      # random-constant drifts (μ = 0), as in DIGEST §11.4
runs: 100
steps: 600
dt_s: 60.0
rmse_range: [100, 600]
trajectory:
  lat_deg: 55.75
  vel_east_mps: 200.0
  vel_north_mps: 0.0
  angular_rates: false          # the seed's discrete model (1.3.4): f dropped (true: (1.3.3), see docs)
  s_manoeuvre:
    accel_mps2: 0.981            # 0.1 g, a_y = ±0.981 m/s²
    half_period_s: 600.0         # sign change every 10 min
truth:
  noise_std:
    accel_x: 2.7777777777777778e-4
    accel_y: 2.7777777777777778e-4
    drift_x: 0.0
    drift_y: 0.0
    drift_z: 0.0
  measurement_std: [0.8333333333333334, 0.8333333333333334]
  initial_std:
    dvx: 1.0
    dvy: 1.0
    alpha: 2.0e-4
    beta: 2.0e-4
    psi: 1.0e-3
    ex: 1.6666666666666667e-7
    ey: 1.6666666666666667e-7
    ez: 1.6666666666666667e-7
estimators:
  - kind: jazwinski
    window: 50
    scale: { rule: literal }
  - kind: jazwinski              # issue 21: thresholded q̂ (the default)
    window: 50
  - kind: bank
  - kind: bank
    bank: { learn_r: false }
