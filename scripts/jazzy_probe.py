#!/usr/bin/env python3
"""Measurements of real ROS 2 Jazzy rclpy (PyPI wheels, Fast DDS) behind the test harness, each in
a fresh network namespace (navros.hermetic; run as root). Run with the Jazzy venv's python:

    PY=$(scripts/jazzy_env.sh) && NAVC_BIN_DIR=$PWD/target/release "$PY" scripts/jazzy_probe.py [N]

discovery  time until an rclpy probe and a freshly started nav_correction_node (RustDDS) match
           both ways, and until a late-joining rclpy participant (started 0.7 s after the first)
           matches an earlier one; N runs each
spin       the cost of one navros.spin_once(node, 0) with four subscriptions, per backend
shm        the Fast DDS shared-memory segments an rclpy participant creates in /dev/shm, by
           ROS_AUTOMATIC_DISCOVERY_RANGE and FASTDDS_BUILTIN_TRANSPORTS
"""

import glob
import os
import statistics
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "scripts"))

import navros  # noqa: E402
from navros.hermetic import run_in_netns  # noqa: E402

LATE = r"""
import sys, time
sys.path.insert(0, sys.argv[1])
import navros
navros.init()
n = navros.create_node("late")
s = n.create_subscription("std_msgs/msg/String", "/t", lambda m: None)
t0 = time.monotonic()
navros.spin_until(n, lambda: s.get_publisher_count() > 0, 10)
print(round(time.monotonic() - t0, 3), flush=True)
navros.shutdown()
"""


def _node_discovery():
    exe = os.path.join(os.environ.get("NAVC_BIN_DIR") or os.path.join(ROOT, "target", "release"), "nav_correction_node")
    proc = subprocess.Popen([exe, "--ros-args"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        t0 = time.monotonic()
        navros.init()
        n = navros.create_node("probe")
        pub = n.create_publisher("nav_correction_msgs/msg/InsSolution", "/ins/solution")
        sub = n.create_subscription("diagnostic_msgs/msg/DiagnosticArray", "/diagnostics", lambda m: None)
        navros.spin_until(n, lambda: pub.get_subscription_count() > 0 and sub.get_publisher_count() > 0, 15)
        dt = time.monotonic() - t0
        navros.shutdown()
    finally:
        proc.terminate()
        proc.wait(5)
    return round(dt, 3)


def _late_joiner():
    navros.init()
    n = navros.create_node("early")
    n.create_publisher("std_msgs/msg/String", "/t")
    time.sleep(0.7)     # what is measured: a joiner arriving after this participant's own discovery burst
    out = subprocess.run([sys.executable, "-c", LATE, os.path.join(ROOT, "scripts")], capture_output=True, text=True,
                         timeout=20).stdout.strip()
    navros.shutdown()
    return float(out)


def _spin_cost():
    navros.init()
    n = navros.create_node("x")
    for t in ("/a", "/b", "/c", "/d"):
        n.create_subscription("std_msgs/msg/String", t, lambda m: None)
    k = 3000
    t0 = time.perf_counter()
    for _ in range(k):
        navros.spin_once(n, timeout_sec=0.0)
    dt = (time.perf_counter() - t0) / k
    navros.shutdown()
    return round(dt * 1e6, 1)


def _shm(discovery_range, transports):
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery_range
    os.environ["FASTDDS_BUILTIN_TRANSPORTS"] = transports
    navros.init()
    n = navros.create_node("x")
    n.create_publisher("std_msgs/msg/String", "/t")
    time.sleep(0.3)     # a fixed wait: under UDPv4 alone the expected answer is no segment at all
    segs = sorted(os.path.basename(p) for p in glob.glob("/dev/shm/*fastrtps*"))
    navros.shutdown()
    return segs


def main() -> int:
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 8
    for name, fn in (("rclpy probe <-> nav_correction_node", _node_discovery), ("rclpy late joiner <-> rclpy", _late_joiner)):
        ts = [run_in_netns(fn, backend="rclpy", timeout_s=60) for _ in range(runs)]
        print(f"discovery {name}: {ts} s (median {statistics.median(ts)})", flush=True)
    for b in ("cyclonedds", "rclpy"):
        print(f"spin_once(0) with 4 subscriptions, {b}: {run_in_netns(_spin_cost, backend=b, timeout_s=60)} µs", flush=True)
    for rng, tr in (("LOCALHOST", "UDPv4"), ("SUBNET", "UDPv4"), ("SUBNET", "DEFAULT")):
        print(f"shm segments, ROS_AUTOMATIC_DISCOVERY_RANGE={rng} FASTDDS_BUILTIN_TRANSPORTS={tr}: "
              f"{run_in_netns(_shm, rng, tr, backend='rclpy', timeout_s=60)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
