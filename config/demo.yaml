# Demo and end-to-end parameters: the manoeuvres scenario at 20× real time on sim time.
# At 20× a wall-clock delivery jitter of 10 ms is 0.2 s of sim time, so the re-ordering window is
# widened to 1 s of sim time (= 50 ms wall).
# Depth 100: at 20× the INS stream is 2 kHz, and a keep-last reader that falls 10 samples behind
# during a scheduling hiccup would lose samples even over reliable transport.
/**:
  ros__parameters:
    use_sim_time: true
    qos_depth: 100
platform_sim:
  ros__parameters:
    scenario: manoeuvres
    rate_factor: 20.0
    truth_decimation: 10
nav_correction_node:
  ros__parameters:
    filter:
      estimator: kalman
      lateness_s: 1.0
