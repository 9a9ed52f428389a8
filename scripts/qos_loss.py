#!/usr/bin/env python3
"""What the node's input reader QoS loses under load (issue 19): platform_sim → nav_correction_node
with the INS reader as `default` (reliable + best-effort companion), `best_effort` or `reliable`
(`qos_overrides./ins/solution.subscription.reliability:=…`), and the simulator's INS writer reliable
(its default) or best effort (`--sim-publisher best_effort`, a sensor-data driver), each run in its own network
namespace beside K busy loops (bounded by the run), optionally with the node stopped (SIGSTOP)
for `--stall-ms` once a second — a node starved of CPU. Counts per run: INS the simulator sent,
the node received, and the node's `lost` (gaps in the writer's sequence numbers), from its last
/diagnostics report (read by a real rclpy subscriber).

Usage (from the repo root, under the Jazzy venv's python; root, for the namespaces):
  target/jazzy-venv/bin/python scripts/qos_loss.py [--runs 3] [--sim-seconds 400] [--rate 20]
      [--load 2] [--stall-ms 0] [--sim-depth 10] [--readers default,best_effort,reliable]
      [--sim-publisher reliable]
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "scripts"))
from navros.hermetic import run_in_netns  # noqa: E402

BIN = os.environ.get("NAVC_BIN_DIR") or os.path.join(ROOT, "target", "release")


def _one(reader: str, a) -> dict:
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    rclpy.init()
    node_args = ["-p", "diagnostics_period_s:=0.5"]
    if reader != "default":
        node_args += ["-p", f"qos_overrides./ins/solution.subscription.reliability:={reader}"]
    logs = {k: open(f"/tmp/qos_loss_{k}.log", "w+") for k in ("node", "sim")}
    node = subprocess.Popen([os.path.join(BIN, "nav_correction_node"), "--ros-args", *node_args],
                            stdout=logs["node"], stderr=subprocess.STDOUT)
    busy = [subprocess.Popen([sys.executable, "-c", "import time\nend=time.time()+%f\nwhile time.time()<end: pass" % (a.sim_seconds / a.rate + 30)])
            for _ in range(a.load)]
    peer = rclpy.create_node("qos_loss_judge")
    got = []
    peer.create_subscription(DiagnosticArray, "/diagnostics", got.append, QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    end = time.monotonic() + 15
    while not got and time.monotonic() < end:
        rclpy.spin_once(peer, timeout_sec=0.05)
    sim = subprocess.Popen([os.path.join(BIN, "platform_sim"), "--ros-args", "-p", "scenario:=manoeuvres",
                            "-p", f"duration_s:={a.sim_seconds}", "-p", f"rate_factor:={a.rate}", "-p", f"qos_depth:={a.sim_depth}",
                            "-p", f"qos_overrides./ins/solution.publisher.reliability:={a.sim_publisher}"],
                           stdout=logs["sim"], stderr=subprocess.STDOUT)
    stop = threading.Event()

    def staller():
        while not stop.wait(1.0 - a.stall_ms / 1000):
            node.send_signal(signal.SIGSTOP)
            time.sleep(a.stall_ms / 1000)
            node.send_signal(signal.SIGCONT)

    st = threading.Thread(target=staller, daemon=True)
    if a.stall_ms > 0:
        st.start()
    while sim.poll() is None:
        rclpy.spin_once(peer, timeout_sec=0.05)
    stop.set()
    if a.stall_ms > 0:
        st.join()
    node.send_signal(signal.SIGCONT)
    n = len(got)
    end = time.monotonic() + 5
    while len(got) < n + 2 and time.monotonic() < end:
        rclpy.spin_once(peer, timeout_sec=0.05)
    node.send_signal(signal.SIGINT)
    node.wait(10)
    for b in busy:
        b.kill()
        b.wait()
    vals = {}
    for s in got[-1].status if got else []:
        if s.name.endswith("input /ins/solution"):
            vals = {kv.key: kv.value for kv in s.values}
    logs["sim"].seek(0)
    sent = None
    for line in logs["sim"].read().splitlines():
        if "sent ins " in line:
            sent = int(line.split("sent ins ")[1].split()[0])
    peer.destroy_node()
    rclpy.shutdown()
    return {"reader": reader, "sent": sent, "received": int(vals.get("received", -1)), "lost": int(vals.get("lost", -1))}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--sim-seconds", type=float, default=400.0)
    ap.add_argument("--rate", type=float, default=20.0)
    ap.add_argument("--load", type=int, default=2)
    ap.add_argument("--stall-ms", type=float, default=0.0)
    ap.add_argument("--sim-depth", type=int, default=10)
    ap.add_argument("--readers", default="default,best_effort,reliable")
    ap.add_argument("--sim-publisher", choices=("reliable", "best_effort"), default="reliable")
    a = ap.parse_args()
    readers = a.readers.split(",")
    print(f"command: {' '.join([os.path.basename(sys.executable), *sys.argv])}")
    total = {r: [0, 0, 0] for r in readers}
    for i in range(a.runs):
        for reader in readers:
            r = run_in_netns(_one, reader, a, timeout_s=a.sim_seconds / a.rate + 90)
            t = total[reader]
            t[0] += r["sent"] or 0
            t[1] += r["received"]
            t[2] += r["lost"]
            print(f"run {i + 1} {reader:11s}: sent {r['sent']} received {r['received']} lost {r['lost']}", flush=True)
    for reader, (s, rcv, lost) in total.items():
        print(f"{reader:11s} ({a.sim_publisher} publisher): {rcv}/{s} INS received ({100.0 * (s - rcv) / max(s, 1):.3f} % missing), {lost} counted lost")
    return 0


if __name__ == "__main__":
    sys.exit(main())
