# Demo and end-to-end parameters: the manoeuvres scenario at 20× real time on sim time.
# At 20× a wall-clock delivery jitter of 10 ms is 0.2 s of sim time; the node's fusion horizon
# (filter.max_latency_s, default 1 s of sim time = 50 ms wall) absorbs it.
# Depth 1000: at 20× the INS stream is 2 kHz; RustDDS keeps max(64, depth) unread samples per
# reader, so 1000 rides out a 0.5 s stall of the node under CPU contention (docs/ros.md).
/**:
  ros__parameters:
    use_sim_time: true
    qos_depth: 1000
platform_sim:
  ros__parameters:
    scenario: manoeuvres
    rate_factor: 20.0
    truth_decimation: 10
nav_correction_node:
  ros__parameters:
    filter:
      estimator: kalman
