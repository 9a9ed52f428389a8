# The demo (scripts/demo.sh): platform_sim plays the manoeuvres scenario at 20× real time on sim
# time and nav_correction_node corrects the INS from it, both with the parameter file
# config/demo.yaml. Run from the repository root:
#   python3 scripts/navros_cli launch config/launch/demo.yaml [duration_s:=900] [qos_depth:=1000]
# (scripts/demo.sh does this through scripts/demo_monitor.py, which also scores the run).
# The simulator is required: when the scenario ends it exits and the launcher stops the node.
#
# qos_depth: at 20× the INS runs at 2000 msg/s, so the default keep-last 10 is 5 ms of history;
# one scheduling hiccup of a subscriber (easily 50 ms on a busy 2-core machine) and the reliable
# writer overwrites unacknowledged samples. 1000 is 0.5 s wall at 2 kHz.
launch:
  - arg: {name: duration_s, default: "null"}       # simulated seconds; null = the scenario's (3600 s)
  - arg: {name: qos_depth, default: "1000"}        # keep-last depth of every endpoint of both nodes
  - arg: {name: sim_qos_depth, default: $(var qos_depth)}
  - arg: {name: node_qos_depth, default: $(var qos_depth)}
  - arg: {name: params, default: config/demo.yaml}
  - arg: {name: log_level, default: info}
  - node:
      executable: target/release/nav_correction_node
      name: nav_correction_node
      parameters: [$(var params), {qos_depth: $(var node_qos_depth)}]
      ros_arguments: [--log-level, $(var log_level)]
  - node:
      executable: target/release/platform_sim
      name: platform_sim
      parameters: [$(var params), {duration_s: $(var duration_s), qos_depth: $(var sim_qos_depth)}]
      ros_arguments: [--log-level, $(var log_level)]
      required: true
