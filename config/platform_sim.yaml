# platform_sim parameters (ROS 2 parameter-file shape); every key with its default and unit.
# Use: platform_sim --ros-args --params-file config/platform_sim.yaml [-p rate_factor:=20]
# Offline: navc simulate --params config/platform_sim.yaml [-p seed:=7] --out LOG (scenario, seed, duration_s, truth_rate_hz)
platform_sim:
  ros__parameters:
    scenario: manoeuvres         # built-in: cruise manoeuvres gnss_outage doppler_only autonomous vibration; or a file path
    seed: null                   # overrides the scenario's seed (integer); null = the scenario's
    duration_s: null             # simulated time, s; null = the scenario's
    rate_factor: 1.0             # simulated seconds per wall second (0 < f <= 10000)
    truth_rate_hz: null          # truth/INS/precession rate, Hz; null = the scenario's (100)
    truth_decimation: 1          # publish /sim/truth every N ticks (INS goes out every tick)
    qos_depth: 10                # keep-last depth of every endpoint; all reliable + volatile
    # qos_overrides:             # per-topic QoS of the publishers (none by default), as the node's: qos_overrides.<topic>.publisher.<policy>
    #   /ins/solution: {publisher: {reliability: best_effort, depth: 5}}   # e.g. play as a sensor-data driver would
    frame_id: map                # header frame of INS/GNSS/truth (ENU)
    child_frame_id: base_link    # header frame of DISS and precession angles (body)
    wait_for_subscriber_s: 10.0  # wait (wall) at most this long for a subscriber of each wait_for_topics before playing; 0 = don't
    wait_for_topics: [/ins/solution]  # topics (as published, after remapping) that need a matched subscriber before playing; [] = none
    linger_s: 0.5                # keep /clock ticking this long after the end, s (wall)
