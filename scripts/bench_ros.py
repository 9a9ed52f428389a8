#!/usr/bin/env python3
"""ROS-side benchmark of nav_correction_node over loopback DDS (issue 4 "Must show").

Three measurements, each against a freshly started `target/release/nav_correction_node`:

1. latency   INS in -> /nav/corrected out at 200 Hz (default 2 s warm-up + 20 s), next to a
             pure-DDS Python echo peer (a second Python process that takes /bench/ins and
             republishes the same InsSolution on /bench/echo). Both round trips start and end in
             this process with the same Python publisher/subscriber code, so the Python overhead
             is in both and node/echo is the figure to read. Node and echo messages interleave
             half a period apart in one run (same machine state). Sub-phases: INS only, then
             INS + GNSS velocity at 10 Hz (the filter updating).
2. ramp      highest lossless INS rate: 250 (5 s), 500 (5 s), 1000 (60 s), 2000, 4000, 8000 Hz
             (10 s); INS comes from a separate sender process (so receiving does not slow sending),
             this process counts /nav/corrected by stamp with a deep reader (depth 1000) so only the
             node's side can lose. Per rate: achieved send rate, what the node itself received (its
             /diagnostics), corrected received, loss ranges, latency (also per second), node /
             sender / counter CPU, UDP error counters. Stops after the first lossy rate, reruns that
             rate with qos_depth 100 on a fresh node (is it buffering or capacity?), and runs the
             same sender and counter around the Python echo peer at 1000 Hz as a reference.
             On 2 cores one Python sender tops out at ~5-6.5 kHz while the counter also runs; two
             senders (--senders 2) are two publishers on one topic, and the node follows the first
             and ignores the other (its policy since issue 9, docs/ros.md): use one.
3. resources node VmRSS/VmHWM (/proc/PID/status) and CPU (utime+stime of /proc/PID/stat over the
             window, % of one core) at 100 Hz INS + 10 Hz GNSS + 10 Hz DISS + 100 Hz precession
             angles for 30 s.

Stamps are sequence-unique on a microsecond grid starting at --stamp-base-s (default 1000 s;
strictly increasing, as the node requires); the node converts them to f64 seconds and back, which
the microsecond grid survives exactly. Why not the wall clock: the node's estimator starts at
t = 0 and refuses steps longer than 3600 s, so with epoch stamps every estimator step is refused
and /nav/error_estimate stays silent (`--stamp-base-s wall` reproduces it). Send and receive times are time.perf_counter_ns() (CLOCK_MONOTONIC, comparable
across processes on Linux).

Run it inside a fresh network namespace (scripts/bench_ros.sh does; if started elsewhere this
script re-executes itself under `python3 -m navros.hermetic`, which falls back to a loopback-pinned
unique ROS_DOMAIN_ID and says so when unshare is refused). Nothing leaves the host.

    scripts/bench_ros.sh                         # everything, ~3.5-4 min
    scripts/bench_ros.sh --only latency --latency-s 30
    scripts/bench_ros.sh --only ramp --ramp-rates 1000:20,2000,4000 --ramp-s 5
    scripts/bench_ros.sh --only resources --resources-s 10 --out-prefix /tmp/rb

Writes <out-prefix>.json and <out-prefix>.txt (default docs/results/ros_bench.*) and prints the
report. Internal roles (--role echo|sender) are the helper processes it starts.
"""

from __future__ import annotations

import argparse
import array
import datetime
import gc
import json
import math
import os
import platform
import random
import re
import resource
import select
import shlex
import signal
import subprocess
import sys
import tempfile
import time
from typing import Callable, Dict, List, Optional

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
DEFAULT_NODE = os.path.join(ROOT, "target", "release", "nav_correction_node")
DEFAULT_OUT = os.path.join(ROOT, "docs", "results", "ros_bench")

os.environ["NAVROS_BACKEND"] = "cyclonedds"  # the bench measures the Cyclone path, reproducibly
if HERE not in sys.path:
    sys.path.insert(0, HERE)

# Plausible aircraft state (rad, m, ENU m/s, m/s^2)
LAT, LON, ALT = 0.96, 0.5, 5000.0
VEL = (150.0, 80.0, 0.0)
YAW = math.atan2(VEL[1], VEL[0])  # heading from east = track: DISS drift angle 0
GROUND_SPEED = math.hypot(VEL[0], VEL[1])


# ---------------------------------------------------------------------------------------------
# small helpers
# ---------------------------------------------------------------------------------------------

def now_ns() -> int:
    return time.perf_counter_ns()


def private_netns() -> bool:
    """True when this process sees only `lo` (read from /proc/self/net/dev: this netns's view)."""
    try:
        with open("/proc/self/net/dev") as f:
            names = [ln.split(":", 1)[0].strip() for ln in f.readlines()[2:] if ":" in ln]
        return names == ["lo"]
    except OSError:
        return False


def stamp_key(stamp) -> int:
    """builtin_interfaces/Time -> integer microseconds (the node's f64 round trip is < 0.5 us)."""
    return stamp.sec * 1_000_000 + (stamp.nanosec + 500) // 1000


def set_stamp(msg, stamp_us: int):
    msg.header.stamp.sec = stamp_us // 1_000_000
    msg.header.stamp.nanosec = (stamp_us % 1_000_000) * 1000


def pct(sorted_vals: List[float], p: float) -> float:
    """Nearest-rank percentile of an ascending list."""
    if not sorted_vals:
        return float("nan")
    k = max(0, min(len(sorted_vals) - 1, math.ceil(p / 100.0 * len(sorted_vals)) - 1))
    return sorted_vals[k]


def lat_stats(lat_ns: List[int], sent: int) -> dict:
    v = sorted(x / 1e6 for x in lat_ns)  # ms
    n = len(v)
    return {
        "sent": sent,
        "received": n,
        "lost": sent - n,
        "loss_pct": 100.0 * (sent - n) / sent if sent else float("nan"),
        "min_ms": v[0] if v else float("nan"),
        "median_ms": pct(v, 50),
        "p90_ms": pct(v, 90),
        "p99_ms": pct(v, 99),
        "p99_9_ms": pct(v, 99.9),
        "max_ms": v[-1] if v else float("nan"),
        "mean_ms": sum(v) / n if n else float("nan"),
    }


class Msgs:
    """The benchmark's message factory (navros classes)."""

    def __init__(self, seed: int = 4):
        import navros
        g = navros.get_message
        self.Ins = g("nav_correction_msgs/msg/InsSolution")
        self.Cor = g("nav_correction_msgs/msg/CorrectedNavigation")
        self.Odo = g("nav_msgs/msg/Odometry")
        self.Est = g("nav_correction_msgs/msg/ErrorEstimate")
        self.Gnss = g("geometry_msgs/msg/TwistWithCovarianceStamped")
        self.Diss = g("nav_correction_msgs/msg/DopplerVelocity")
        self.Prec = g("nav_correction_msgs/msg/PrecessionAngles")
        self.Diag = g("diagnostic_msgs/msg/DiagnosticArray")
        self.rng = random.Random(seed)

    def ins(self, stamp_us: int):
        m = self.Ins()
        set_stamp(m, stamp_us)
        m.header.frame_id = "map"
        m.latitude, m.longitude, m.altitude = LAT, LON, ALT
        m.velocity.x, m.velocity.y, m.velocity.z = VEL
        m.specific_force.x, m.specific_force.y, m.specific_force.z = 0.0, 0.0, 9.81
        m.roll, m.pitch, m.yaw = 0.0, 0.0, YAW
        m.platform_rate.x, m.platform_rate.y, m.platform_rate.z = 0.0, 0.0, 0.0
        return m

    def gnss(self, stamp_us: int):
        m = self.Gnss()
        set_stamp(m, stamp_us)
        m.header.frame_id = "map"
        r = self.rng
        lin = m.twist.twist.linear
        lin.x, lin.y, lin.z = VEL[0] + r.gauss(0, 0.1), VEL[1] + r.gauss(0, 0.1), r.gauss(0, 0.1)
        cov = [0.0] * 36
        for i in range(3):
            cov[i * 7] = 0.01  # (0.1 m/s)^2
            cov[(i + 3) * 7] = 1e6  # angular: unknown
        m.twist.covariance = cov
        return m

    def diss(self, stamp_us: int):
        m = self.Diss()
        set_stamp(m, stamp_us)
        m.header.frame_id = "base_link"
        m.ground_speed = GROUND_SPEED + self.rng.gauss(0, 0.2)
        m.drift_angle = self.rng.gauss(0, 1e-3)
        m.ground_speed_variance = 0.04
        m.drift_angle_variance = 1e-6
        return m

    def prec(self, stamp_us: int):
        m = self.Prec()
        set_stamp(m, stamp_us)
        m.header.frame_id = "base_link"
        m.delta, m.lambda_angle, m.theta = 1e-4, -2e-4, 5e-5
        return m


class Schedule:
    """Periodic sources on one thread: waits for the next due time in the node's waitset (so
    subscriptions are served while waiting; no busy loop) and fires each source on time."""

    def __init__(self, node, t0_ns: int):
        self.node = node
        self.t0 = t0_ns
        self.sources = []  # [period_ns, offset_ns, fn, k, due]

    def every(self, period_s: float, offset_s: float, fn: Callable[[int, int], None]):
        p, o = int(round(period_s * 1e9)), int(round(offset_s * 1e9))
        self.sources.append([p, o, fn, 0, self.t0 + o])

    def run_until(self, end_ns: int):
        import navros
        while True:
            src = min(self.sources, key=lambda s: s[4]) if self.sources else None
            due = src[4] if src else end_ns
            if due >= end_ns:
                due = end_ns
                src = None
            t = now_ns()
            if due > t:
                navros.spin_once(self.node, (due - t) / 1e9)
                continue
            if src is None:
                navros.spin_once(self.node, 0)
                return
            src[2](src[3], src[4])
            src[3] += 1
            src[4] = self.t0 + src[1] + src[3] * src[0]


def spin_for(node, seconds: float, until: Optional[Callable[[], bool]] = None):
    import navros
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if until is not None and until():
            return True
        navros.spin_once(node, min(0.02, max(0.0, end - time.monotonic())))
    return bool(until and until())


# ---------------------------------------------------------------------------------------------
# the node process
# ---------------------------------------------------------------------------------------------

class NodeProc:
    def __init__(self, exe: str, params: Dict[str, object], label: str):
        self.label = label
        self.log = tempfile.NamedTemporaryFile(prefix=f"nav_node-{label}-", suffix=".log", delete=False)
        self.argv = [exe, "--ros-args"]
        for k, v in params.items():
            self.argv += ["-p", f"{k}:={v}"]
        self.proc = subprocess.Popen(self.argv, stdout=self.log, stderr=subprocess.STDOUT)
        self.pid = self.proc.pid
        self.t_start = time.monotonic()
        self.clk_tck = os.sysconf("SC_CLK_TCK")

    def alive(self) -> bool:
        return self.proc.poll() is None

    def cpu_s(self) -> float:
        """utime + stime of all threads, seconds."""
        with open(f"/proc/{self.pid}/stat") as f:
            rest = f.read().rsplit(")", 1)[1].split()
        return (int(rest[11]) + int(rest[12])) / self.clk_tck  # fields 14, 15 of stat(5)

    def status(self) -> dict:
        out = {}
        with open(f"/proc/{self.pid}/status") as f:
            for ln in f:
                k, _, v = ln.partition(":")
                if k in ("VmRSS", "VmHWM", "VmSize", "Threads"):
                    v = v.split()
                    out[k] = int(v[0]) if k == "Threads" else int(v[0]) / 1024.0  # MiB
        return out

    def stop(self) -> dict:
        rc = None
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                rc = self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                rc = self.proc.wait()
        else:
            rc = self.proc.returncode
        self.log.flush()
        with open(self.log.name, encoding="utf-8", errors="replace") as f:
            text = f.read()
        lines = text.splitlines()
        noteworthy = [ln for ln in lines if re.search(r"\[(WARN|WARNING|ERROR|FATAL)\]|^(WARN|ERROR)|panicked", ln)]
        summary = [ln for ln in lines if "shutting down" in ln]
        return {"exit_code": rc, "log": self.log.name, "log_lines": len(lines),
                "warnings_errors": noteworthy[:40], "warnings_errors_count": len(noteworthy),
                "shutdown_summary": summary[-1] if summary else None, "argv": self.argv}


class EchoProc:
    """The Python echo peer in the node's place (ramp reference): same interface as NodeProc."""

    def __init__(self, depth: int):
        self.p = helper(["--role", "echo", "--qos-depth", str(depth)])
        read_line(self.p, 20, "READY")
        self.pid = self.p.pid
        self.clk_tck = os.sysconf("SC_CLK_TCK")
        self.log = type("L", (), {"name": "(echo helper: no log)"})()
        self.proc = self.p

    def alive(self):
        return self.p.poll() is None

    cpu_s = NodeProc.cpu_s
    status = NodeProc.status

    def stop(self):
        stop_helper(self.p)
        return {"exit_code": self.p.returncode, "log_lines": 0, "warnings_errors": [],
                "warnings_errors_count": 0, "shutdown_summary": "(Python echo peer)"}


def wait_matched(pub_sub_pairs, node, timeout_s: float, what: str, proc: Optional[NodeProc] = None):
    """Wait until every publisher has a subscriber and every subscription a publisher."""
    def ok():
        for kind, e in pub_sub_pairs:
            n = e.get_subscription_count() if kind == "pub" else e.get_publisher_count()
            if n < 1:
                return False
        return True
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if proc is not None and not proc.alive():
            raise RuntimeError(f"{what}: the node exited (code {proc.proc.returncode}); log {proc.log.name}")
        if spin_for(node, 0.1, ok):
            return time.monotonic()
    raise RuntimeError(f"{what}: no DDS match within {timeout_s} s")


class DiagTap:
    """Keeps the last /diagnostics values (the node's own counters)."""

    def __init__(self):
        self.last = None
        self.count = 0

    def __call__(self, msg):
        self.count += 1
        d = {}
        for st in msg.status:
            d[st.name] = {"level": int(st.level), "message": st.message,
                          **{kv.key: kv.value for kv in st.values}}
        self.last = d


# ---------------------------------------------------------------------------------------------
# helper processes
# ---------------------------------------------------------------------------------------------

def helper(role_args: List[str]) -> subprocess.Popen:
    env = dict(os.environ)
    env["PYTHONPATH"] = HERE + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return subprocess.Popen([sys.executable, os.path.abspath(__file__), *role_args],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)


def read_line(p: subprocess.Popen, timeout_s: float, expect: str) -> str:
    r, _, _ = select.select([p.stdout], [], [], timeout_s)
    if not r:
        raise RuntimeError(f"helper {p.args[2:]} said nothing within {timeout_s} s (expected {expect})")
    ln = p.stdout.readline().strip()
    if not ln.startswith(expect):
        raise RuntimeError(f"helper {p.args[2:]}: expected {expect!r}, got {ln!r} (exit {p.poll()})")
    return ln[len(expect):].strip()


def stop_helper(p: subprocess.Popen):
    try:
        p.stdin.close()  # a sender waits on stdin after DONE: EOF lets it shut down cleanly
    except (OSError, ValueError):
        pass
    try:
        p.wait(3)
    except subprocess.TimeoutExpired:
        pass
    if p.poll() is None:
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


_stop = False


def _on_term(signum, frame):
    global _stop
    _stop = True


def role_echo(a):
    """Pure-DDS reference: /bench/ins -> the same InsSolution on /bench/echo."""
    import navros
    signal.signal(signal.SIGTERM, _on_term)
    signal.signal(signal.SIGINT, _on_term)
    navros.init()
    node = navros.create_node("bench_echo")
    m = Msgs()
    pub = node.create_publisher(m.Ins, "/bench/echo", qos_depth=a.qos_depth)
    node.create_subscription(m.Ins, "/bench/ins", pub.publish, qos_depth=a.qos_depth)
    print("READY", flush=True)
    t0 = resource.getrusage(resource.RUSAGE_SELF)
    while not _stop:
        navros.spin_once(node, 0.1)
    t1 = resource.getrusage(resource.RUSAGE_SELF)
    print("DONE " + json.dumps({"cpu_s": t1.ru_utime + t1.ru_stime - t0.ru_utime - t0.ru_stime}), flush=True)
    navros.shutdown()


def role_sender(a):
    """Publish `count` INS messages of one ramp phase: global index k = index, index+n, ... at
    start + k/rate (absolute schedule, sleep only; a late message goes out at once so the mean
    rate holds). Writes the actual send times (int64 ns per own message) to --times-file."""
    import navros
    signal.signal(signal.SIGTERM, _on_term)
    navros.init()
    node = navros.create_node(f"bench_sender_{a.index}")
    m = Msgs()
    pub = node.create_publisher(m.Ins, a.topic, qos_depth=a.qos_depth)
    end = time.monotonic() + 20
    while pub.get_subscription_count() < 1 and time.monotonic() < end:
        time.sleep(0.02)
    if pub.get_subscription_count() < 1:
        print(f"FAIL no subscriber on {a.topic}", flush=True)
        return
    time.sleep(0.5)  # our writer sees the node's reader; give the node's side time to see ours
    print("READY", flush=True)
    go = sys.stdin.readline().split()
    if not go or go[0] != "GO":
        return
    start = int(go[1])
    period = 1e9 / a.rate
    step_us = 1e6 / a.rate
    times = array.array("q")
    lags = []
    slow = []  # publish() calls over 10 ms (a reliable writer blocking on a full history)
    ru0 = resource.getrusage(resource.RUSAGE_SELF)
    gc_was = gc.isenabled()
    gc.disable()  # no collector pauses in the send loop (messages are not cyclic)
    k = a.index
    sleep = time.sleep
    while k < a.count and not _stop:
        due = start + int(k * period)
        t = now_ns()
        if due - t > 150_000:
            sleep((due - t - 100_000) / 1e9)
            t = now_ns()
        msg = m.ins(a.stamp_base_us + int(round(k * step_us)))
        t = now_ns()
        pub.publish(msg)
        c = now_ns() - t
        if c > 10_000_000:
            slow.append(c)
        times.append(t)
        lags.append(t - due)
        k += a.nsenders
    if gc_was:
        gc.enable()
    ru1 = resource.getrusage(resource.RUSAGE_SELF)
    with open(a.times_file, "wb") as f:
        times.tofile(f)
    pub.wait_for_acknowledgments(2.0)
    n = len(times)
    lags.sort()
    res = {
        "sent": n,
        "span_s": (times[-1] - times[0]) / 1e9 if n > 1 else 0.0,
        "achieved_hz": (n - 1) / ((times[-1] - times[0]) / 1e9) * a.nsenders if n > 1 and times[-1] > times[0] else 0.0,
        "lag_p50_ms": pct(lags, 50) / 1e6 if lags else None,
        "lag_p99_ms": pct(lags, 99) / 1e6 if lags else None,
        "lag_max_ms": lags[-1] / 1e6 if lags else None,
        "cpu_s": ru1.ru_utime + ru1.ru_stime - ru0.ru_utime - ru0.ru_stime,
        "publish_calls_over_10ms": len(slow),
        "publish_call_max_ms": max(slow) / 1e6 if slow else None,
        "publish_blocked_total_ms": sum(slow) / 1e6,
    }
    print("DONE " + json.dumps(res), flush=True)
    while not _stop and sys.stdin.readline():  # wait for the orchestrator to let go
        pass
    navros.shutdown()


# ---------------------------------------------------------------------------------------------
# 1. latency
# ---------------------------------------------------------------------------------------------

def bench_latency(a, stamp_base_us: int) -> dict:
    import navros
    echo = helper(["--role", "echo", "--qos-depth", str(a.qos_depth)])
    read_line(echo, 20, "READY")
    nodep = NodeProc(a.node, {"qos_depth": a.qos_depth}, "latency")
    navros.init()
    try:
        node = navros.create_node("bench_latency")
        M = Msgs()
        sent_node: Dict[int, int] = {}
        sent_echo: Dict[int, int] = {}
        recv_node: Dict[int, int] = {}
        recv_echo: Dict[int, int] = {}
        odo_keys = set()
        dups = {"node": 0, "echo": 0}
        n_est = [0]

        def on_cor(msg):
            t = now_ns()
            k = stamp_key(msg.header.stamp)
            if k in recv_node:
                dups["node"] += 1
            else:
                recv_node[k] = t

        def on_echo(msg):
            t = now_ns()
            k = stamp_key(msg.header.stamp)
            if k in recv_echo:
                dups["echo"] += 1
            else:
                recv_echo[k] = t

        diag = DiagTap()
        pub_ins = node.create_publisher(M.Ins, "/ins/solution", qos_depth=a.qos_depth)
        pub_gnss = node.create_publisher(M.Gnss, "/gnss/velocity", qos_depth=a.qos_depth)
        pub_echo = node.create_publisher(M.Ins, "/bench/ins", qos_depth=a.qos_depth)
        sub_cor = node.create_subscription(M.Cor, "/nav/corrected", on_cor, qos_depth=a.qos_depth)
        sub_echo = node.create_subscription(M.Ins, "/bench/echo", on_echo, qos_depth=a.qos_depth)
        node.create_subscription(M.Odo, "/nav/odometry", lambda m: odo_keys.add(stamp_key(m.header.stamp)),
                                 qos_depth=a.qos_depth)
        node.create_subscription(M.Est, "/nav/error_estimate", lambda m: n_est.__setitem__(0, n_est[0] + 1),
                                 qos_depth=a.qos_depth)
        node.create_subscription(M.Diag, "/diagnostics", diag, qos_depth=a.qos_depth)
        t_match0 = time.monotonic()
        wait_matched([("pub", pub_ins), ("pub", pub_gnss), ("pub", pub_echo), ("sub", sub_cor), ("sub", sub_echo)],
                     node, 20, "latency", nodep)
        match_s = time.monotonic() - t_match0
        spin_for(node, 0.5)  # let the remaining endpoints (odometry, estimate) match too

        rate = a.latency_rate
        period_s = 1.0 / rate
        period_us = int(round(1e6 / rate))
        gnss_every = max(1, int(round(rate / a.gnss_rate)))
        variants = {"on": ["with_gnss"], "off": ["ins_only"], "both": ["ins_only", "with_gnss"]}[a.latency_gnss]
        results = {}
        stamp = [stamp_base_us]
        for variant in variants:
            gnss = variant == "with_gnss"
            t0 = now_ns() + 20_000_000
            meas_from = t0 + int(a.warmup_s * 1e9)
            meas_to = meas_from + int(a.latency_s * 1e9)
            base = stamp[0]
            ph_sent_node, ph_sent_echo = [], []
            pub_cost = []
            est0 = n_est[0]
            cpu0, w0 = nodep.cpu_s(), now_ns()
            udp0 = udp_counters()
            marks = {}

            def send_node(k, due):
                s = base + k * period_us
                msg = M.ins(s)
                t = now_ns()
                pub_ins.publish(msg)
                pub_cost.append(now_ns() - t)
                if t >= meas_from and "cpu" not in marks:
                    marks["cpu"] = (nodep.cpu_s(), now_ns())
                if t >= meas_from:
                    sent_node[s] = t
                    ph_sent_node.append(s)

            def send_echo(k, due):
                s = base + k * period_us
                msg = M.ins(s)
                t = now_ns()
                pub_echo.publish(msg)
                if t >= meas_from:
                    sent_echo[s] = t
                    ph_sent_echo.append(s)

            def send_gnss(k, due):
                pub_gnss.publish(M.gnss(base + k * gnss_every * period_us))

            sch = Schedule(node, t0)
            sch.every(period_s, 0.0, send_node)
            sch.every(period_s, period_s / 2, send_echo)
            if gnss:
                sch.every(period_s * gnss_every, period_s * 0.75, send_gnss)
            sch.run_until(meas_to)
            cpu_m0, w_m0 = marks.get("cpu", (cpu0, w0))
            cpu1, w1 = nodep.cpu_s(), now_ns()
            udp1 = udp_counters()
            stamp[0] = base + int((meas_to - t0) / 1000) + 1_000_000
            spin_for(node, a.drain_s)
            lat_n = [recv_node[s] - sent_node[s] for s in ph_sent_node if s in recv_node]
            lat_e = [recv_echo[s] - sent_echo[s] for s in ph_sent_echo if s in recv_echo]
            sn, se = lat_stats(lat_n, len(ph_sent_node)), lat_stats(lat_e, len(ph_sent_echo))
            results[variant] = {
                "rate_hz": rate,
                "gnss_hz": a.gnss_rate if gnss else 0,
                "warmup_s": a.warmup_s,
                "measure_s": a.latency_s,
                "node": sn,
                "echo": se,
                "ratio_node_over_echo": {
                    "median": sn["median_ms"] / se["median_ms"] if se["received"] else None,
                    "p99": sn["p99_ms"] / se["p99_ms"] if se["received"] else None,
                },
                "python_publish_call_ms": {"median": pct(sorted(pub_cost), 50) / 1e6,
                                           "p99": pct(sorted(pub_cost), 99) / 1e6},
                "odometry_received_of_measured": sum(1 for s in ph_sent_node if s in odo_keys),
                "error_estimates_received": n_est[0] - est0,
                "udp_delta": udp_delta(udp0, udp1),
                "node_cpu_pct": 100.0 * (cpu1 - cpu_m0) / ((w1 - w_m0) / 1e9),
                "achieved_send_hz": (len(ph_sent_node) - 1) / ((max(sent_node[s] for s in ph_sent_node)
                                                                - min(sent_node[s] for s in ph_sent_node)) / 1e9)
                if len(ph_sent_node) > 1 else None,
            }
        results["duplicates"] = dict(dups)
        results["discovery_match_s"] = match_s
        results["node_rss"] = nodep.status()
        results["diagnostics_last"] = diag.last
    finally:
        navros.shutdown()
        results_node = nodep.stop()
        stop_helper(echo)
    results["node_process"] = results_node
    return results


# ---------------------------------------------------------------------------------------------
# 2. ramp
# ---------------------------------------------------------------------------------------------

def bench_ramp(a, stamp_base_us: int, rates=None, depth=None, label="ramp", target="node") -> dict:
    """target 'node': INS -> node -> /nav/corrected; 'echo': the same senders and counter around the
    Python echo peer (/bench/ins -> /bench/echo), the pure-DDS reference at the same rates."""
    import navros
    depth = depth or a.qos_depth
    rates = rates or a.ramp_rates
    nodep = NodeProc(a.node, {"qos_depth": depth}, label) if target == "node" else EchoProc(depth)
    in_topic, out_topic = ("/ins/solution", "/nav/corrected") if target == "node" else ("/bench/ins", "/bench/echo")
    navros.init()
    phases = []
    out = {"rates": phases, "senders": a.senders, "counter_reader_depth": a.counter_depth,
           "qos_depth_node_and_senders": depth, "target": target}
    try:
        node = navros.create_node("bench_ramp_counter")
        M = Msgs()
        recv: Dict[int, int] = {}
        dup = [0]

        def on_cor(msg):
            t = now_ns()
            k = stamp_key(msg.header.stamp)
            if k in recv:
                dup[0] += 1
            else:
                recv[k] = t

        diag = DiagTap()
        sub = node.create_subscription(M.Cor if target == "node" else M.Ins, out_topic, on_cor,
                                       qos_depth=a.counter_depth)
        node.create_subscription(M.Diag, "/diagnostics", diag, qos_depth=10)
        wait_matched([("sub", sub)], node, 20, "ramp", nodep)
        base = stamp_base_us
        for rate in rates:
            rate, dur = rate if isinstance(rate, tuple) else (rate, a.ramp_s)
            if target == "echo":
                dur = a.ramp_echo_s
            count = int(round(rate * dur))
            step_us = 1e6 / rate
            senders, tfiles = [], []
            for j in range(a.senders):
                tf = tempfile.NamedTemporaryFile(prefix=f"ramp-{rate}-{j}-", suffix=".bin", delete=False)
                tf.close()
                tfiles.append(tf.name)
                senders.append(helper(["--role", "sender", "--rate", str(rate), "--count", str(count),
                                       "--index", str(j), "--nsenders", str(a.senders),
                                       "--stamp-base-us", str(base), "--times-file", tf.name,
                                       "--qos-depth", str(depth), "--topic", in_topic]))
            for p in senders:
                read_line(p, 30, "READY")
            spin_for(node, 0.3)
            diag_before = diag.last
            gc.collect()
            start = now_ns() + 50_000_000
            cpu0, w0 = nodep.cpu_s(), now_ns()
            ru0 = os.times()
            udp0 = udp_counters()
            for p in senders:
                p.stdin.write(f"GO {start}\n")
                p.stdin.flush()
            done = {}
            while len(done) < len(senders):
                navros.spin_once(node, 0.01)
                r, _, _ = select.select([p.stdout for p in senders if p not in done], [], [], 0)
                for f in r:
                    p = next(q for q in senders if q.stdout is f)
                    ln = p.stdout.readline()
                    if ln.startswith("DONE "):
                        done[p] = json.loads(ln[5:])
                    elif not ln:
                        done[p] = {"error": f"sender exited ({p.poll()})"}
                if not nodep.alive():
                    raise RuntimeError(f"node died during the {rate} Hz phase; log {nodep.log.name}")
            cpu1, w1 = nodep.cpu_s(), now_ns()
            ru1 = os.times()
            udp1 = udp_counters()
            keys_lo, keys_hi = base, base + int(round(count * step_us))
            spin_for(node, max(a.drain_s, 1.2))  # stragglers, and one more /diagnostics
            for p in senders:
                stop_helper(p)
            send_t = {}
            for j, fn in enumerate(tfiles):
                arr = array.array("q")
                with open(fn, "rb") as f:
                    arr.frombytes(f.read())
                os.unlink(fn)
                for i, t in enumerate(arr):
                    k = j + i * a.senders
                    send_t[base + int(round(k * step_us))] = t
            got = [recv[s] - t for s, t in send_t.items() if s in recv]
            # where the losses are (message index ranges) and how latency evolves (1 s bins)
            idx_of = {base + int(round(k * step_us)): k for k in range(count)}
            lost_idx = sorted(idx_of[s] for s in send_t if s not in recv)
            ranges = []
            for k in lost_idx:
                if ranges and k == ranges[-1][1] + 1:
                    ranges[-1][1] = k
                else:
                    ranges.append([k, k])
            t_first = min(send_t.values()) if send_t else 0
            bins: Dict[int, List[int]] = {}
            for s_, t in send_t.items():
                if s_ in recv:
                    bins.setdefault(int((t - t_first) // 1_000_000_000), []).append(recv[s_] - t)
            per_s = []
            for b in sorted(bins):
                v = sorted(bins[b])
                per_s.append({"s": b, "n": len(v), "p50_ms": pct(v, 50) / 1e6, "max_ms": v[-1] / 1e6})
            extra = sum(1 for s in recv if keys_lo <= s < keys_hi and s not in send_t)
            res = [done[p] for p in senders]
            sent = sum(r.get("sent", 0) for r in res)
            st = lat_stats(got, sent)
            achieved = (sum(r.get("sent", 0) for r in res) - 1) / (
                (max(send_t.values()) - min(send_t.values())) / 1e9) if len(send_t) > 1 else 0.0
            ph = {
                "rate_hz": rate,
                "duration_s": dur,
                "planned": count,
                "sent": sent,
                "received": st["received"],
                "lost": st["lost"],
                "lossless": st["lost"] == 0 and sent == count,
                "lossless_at_kept_rate": st["lost"] == 0 and sent == count and achieved >= 0.98 * rate,
                "unexpected_stamps": extra,
                "achieved_send_hz": achieved,
                "sender_kept_rate": achieved >= 0.98 * rate,
                "sender_lag_p99_ms": max(r.get("lag_p99_ms") or 0 for r in res),
                "sender_lag_max_ms": max(r.get("lag_max_ms") or 0 for r in res),
                "sender_publish_calls_over_10ms": sum(r.get("publish_calls_over_10ms", 0) for r in res),
                "sender_publish_call_max_ms": max((r.get("publish_call_max_ms") or 0) for r in res),
                "sender_publish_blocked_total_ms": sum(r.get("publish_blocked_total_ms", 0) for r in res),
                "sender_cpu_pct": [100.0 * r.get("cpu_s", 0) / max(1e-9, r.get("span_s", 0)) for r in res],
                "counter_cpu_pct": 100.0 * ((ru1.user + ru1.system) - (ru0.user + ru0.system)) / ((w1 - w0) / 1e9),
                "node_cpu_pct": 100.0 * (cpu1 - cpu0) / ((w1 - w0) / 1e9),
                "latency": {k: st[k] for k in ("median_ms", "p90_ms", "p99_ms", "max_ms")},
                "udp_delta": udp_delta(udp0, udp1),
                "lost_index_ranges": ranges[:20],
                "lost_index_ranges_total": len(ranges),
                "latency_per_second": per_s,
                "node_diag_before": _diag_counters(diag_before),
                "node_diag_after": _diag_counters(diag.last),
            }
            try:
                ph["node_ins_received"] = int(ph["node_diag_after"]["ins_received"]) - int(
                    (ph["node_diag_before"] or {}).get("ins_received") or 0)
            except (TypeError, KeyError, ValueError):
                ph["node_ins_received"] = None
            phases.append(ph)
            print(f"  {label} {rate:>6} Hz x {dur:g} s (depth {depth}): sent {sent} ({achieved:.0f} Hz achieved), "
                  f"received {st['received']}, lost {st['lost']}, node CPU {ph['node_cpu_pct']:.0f} %, "
                  f"latency p50 {st['median_ms']:.3f} ms p99 {st['p99_ms']:.3f} ms, "
                  f"UDP {ph['udp_delta']}", file=sys.stderr, flush=True)
            base = keys_hi + 2_000_000 + int(dur * 1e6)
            if not ph["lossless"] and not a.ramp_continue:
                break
        out["duplicates"] = dup[0]
        out["node_rss"] = nodep.status()
        out["diagnostics_last"] = diag.last
    finally:
        navros.shutdown()
        out["node_process"] = nodep.stop()
    lossless = [p for p in phases if p["lossless"]]
    out["highest_lossless_hz"] = max((p["rate_hz"] for p in lossless), default=None)
    out["highest_lossless_achieved_hz"] = max((p["achieved_send_hz"] for p in lossless), default=None)
    out["highest_lossless_at_kept_rate_hz"] = max((p["rate_hz"] for p in phases if p["lossless_at_kept_rate"]),
                                                  default=None)
    out["first_lossy_hz"] = next((p["rate_hz"] for p in phases if not p["lossless"]), None)
    return out


def _diag_counters(d):
    if not d:
        return None
    out = {}
    for name, st in d.items():
        if name.endswith(": filter"):
            for k in ("late", "rejected_input", "refused_steps", "publish_failures", "inputs_accepted", "mode", "resets",
                      "ins_to_corrected_p50_us", "ins_to_corrected_p99_us", "ins_to_corrected_max_us"):
                out[k] = st.get(k)
        elif "/ins/solution" in name:
            for k in ("received", "malformed", "rejected", "late", "lost"):
                out["ins_" + k] = st.get(k)
    return out


# ---------------------------------------------------------------------------------------------
# 3. resources
# ---------------------------------------------------------------------------------------------

def bench_resources(a, stamp_base_us: int) -> dict:
    import navros
    nodep = NodeProc(a.node, {"qos_depth": a.qos_depth}, "resources")
    navros.init()
    out = {}
    try:
        node = navros.create_node("bench_resources")
        M = Msgs()
        got = [0, 0, 0]
        diag = DiagTap()
        pubs = {
            "ins": node.create_publisher(M.Ins, "/ins/solution", qos_depth=a.qos_depth),
            "gnss": node.create_publisher(M.Gnss, "/gnss/velocity", qos_depth=a.qos_depth),
            "diss": node.create_publisher(M.Diss, "/doppler/velocity", qos_depth=a.qos_depth),
            "prec": node.create_publisher(M.Prec, "/gyro/precession_angles", qos_depth=a.qos_depth),
        }
        cor_keys = set()
        rx_t = []

        def on_cor(m):
            got[0] += 1
            rx_t.append(now_ns())
            cor_keys.add(stamp_key(m.header.stamp))

        sub = node.create_subscription(M.Cor, "/nav/corrected", on_cor, qos_depth=a.res_reader_depth or a.qos_depth)
        node.create_subscription(M.Est, "/nav/error_estimate", lambda m: got.__setitem__(1, got[1] + 1),
                                 qos_depth=a.qos_depth)
        odo_keys = set()

        def on_odo(m):
            got[2] += 1
            odo_keys.add(stamp_key(m.header.stamp))

        node.create_subscription(M.Odo, "/nav/odometry", on_odo, qos_depth=a.res_reader_depth or a.qos_depth)
        node.create_subscription(M.Diag, "/diagnostics", diag, qos_depth=10)
        wait_matched([("pub", p) for p in pubs.values()] + [("sub", sub)], node, 20, "resources", nodep)
        spin_for(node, 0.5)
        idle = nodep.status()
        rate = a.res_ins_rate
        period_us = int(round(1e6 / rate))
        t0 = now_ns() + 20_000_000
        meas_from = t0 + int(a.warmup_s * 1e9)
        meas_to = meas_from + int(a.resources_s * 1e9)
        base = stamp_base_us
        sent = {"ins": 0, "gnss": 0, "diss": 0, "prec": 0}
        rss = []
        marks = {}
        sub_every = max(1, int(round(rate / 10)))

        ins_keys = []

        def mk(kind, build, every):
            def fire(k, due):
                s = base + k * every * period_us
                pubs[kind].publish(build(s))
                sent[kind] += 1
                if kind == "ins":
                    ins_keys.append(s)
            return fire

        def sample(k, due):
            t = now_ns()
            if t >= meas_from:
                if "start" not in marks:
                    marks["start"] = (nodep.cpu_s(), t, dict(sent), got[0])
                rss.append(nodep.status())

        sch = Schedule(node, t0)
        sch.every(1.0 / rate, 0.0, mk("ins", M.ins, 1))
        sch.every(1.0 / a.res_prec_rate, 0.5 / rate, mk("prec", M.prec, int(round(rate / a.res_prec_rate))))
        sch.every(sub_every / rate, 0.25 / rate, mk("gnss", M.gnss, sub_every))
        sch.every(sub_every / rate, 0.75 / rate, mk("diss", M.diss, sub_every))
        sch.every(1.0, a.warmup_s + 0.1 / rate, sample)
        sch.run_until(meas_to)
        cpu1, w1 = nodep.cpu_s(), now_ns()
        end_status = nodep.status()
        cpu0, w0, sent0, got0 = marks["start"]
        window_s = (w1 - w0) / 1e9
        spin_for(node, a.drain_s)
        out = {
            "rates_hz": {"ins": rate, "gnss": rate / sub_every, "diss": rate / sub_every, "prec": a.res_prec_rate},
            "window_s": window_s,
            "warmup_s": a.warmup_s,
            "node_cpu_s": cpu1 - cpu0,
            "node_cpu_pct_of_one_core": 100.0 * (cpu1 - cpu0) / window_s,
            "rss_idle_mib": idle.get("VmRSS"),
            "rss_mean_mib": sum(r["VmRSS"] for r in rss) / len(rss) if rss else None,
            "rss_max_mib": max(r["VmRSS"] for r in rss) if rss else None,
            "rss_end_mib": end_status.get("VmRSS"),
            "hwm_end_mib": end_status.get("VmHWM"),
            "vmsize_end_mib": end_status.get("VmSize"),
            "threads": end_status.get("Threads"),
            "sent_in_window": {k: sent[k] - sent0[k] for k in sent},
            "sent_total": dict(sent),
            "corrected_received_total": got[0],
            "corrected_max_receive_gap_ms": max((b - a_) / 1e6 for a_, b in zip(rx_t, rx_t[1:])) if len(rx_t) > 1 else None,
            "corrected_reader_depth": a.res_reader_depth or a.qos_depth,
            "corrected_missing_ins_indices": [i for i, k in enumerate(ins_keys) if k not in cor_keys][:50],
            "odometry_missing_ins_indices": [i for i, k in enumerate(ins_keys) if k not in odo_keys][:50],
            "error_estimates_received_total": got[1],
            "odometry_received_total": got[2],
            "rss_target_mib": 40,
            "rss_target_met": (end_status.get("VmHWM") or 1e9) <= 40,
            "diagnostics_last": diag.last,
        }
    finally:
        navros.shutdown()
        out["node_process"] = nodep.stop()
    return out


# ---------------------------------------------------------------------------------------------
# report
# ---------------------------------------------------------------------------------------------

def udp_counters() -> dict:
    """This network namespace's UDP counters (/proc/net/snmp): drops on loopback show here."""
    try:
        with open("/proc/net/snmp") as f:
            rows = [ln.split() for ln in f if ln.startswith("Udp:")]
        return {k: int(v) for k, v in zip(rows[0][1:], rows[1][1:])}
    except (OSError, IndexError, ValueError):
        return {}


def udp_delta(u0: dict, u1: dict) -> dict:
    keys = ("InDatagrams", "InErrors", "RcvbufErrors", "SndbufErrors", "NoPorts")
    return {k: u1.get(k, 0) - u0.get(k, 0) for k in keys if k in u1}


def python_costs(reps: int = 2000) -> dict:
    """Median cost of the Python-side (de)serialisation that sits in both round trips, us."""
    M = Msgs()
    ins = M.ins(1_000_000_000)
    ib = ins.serialize()
    cb = M.Cor(mode="gnss", velocity_covariance=[0.01, 0.0, 0.0, 0.01]).serialize()

    def med(fn):
        v = []
        for _ in range(reps):
            t = now_ns()
            fn()
            v.append(now_ns() - t)
        v.sort()
        return v[len(v) // 2] / 1000.0
    return {"build_ins_us": med(lambda: M.ins(1_000_000_000)), "serialize_ins_us": med(ins.serialize),
            "deserialize_ins_us": med(lambda: M.Ins.deserialize(ib)),
            "deserialize_corrected_us": med(lambda: M.Cor.deserialize(cb))}


def cpu_jiffies():
    """(busy, total) jiffies of the whole machine from /proc/stat."""
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    idle = v[3] + (v[4] if len(v) > 4 else 0)
    return sum(v) - idle, sum(v)


def machine_busy_pct(j0, j1) -> float:
    """Whole-machine CPU busy between two cpu_jiffies() samples, % of all cores."""
    return 100.0 * (j1[0] - j0[0]) / max(1, j1[1] - j0[1])


def machine_note(a) -> dict:
    cpu = "?"
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), "?")
    except OSError:
        pass
    with open("/proc/loadavg") as f:
        load = f.read().split()[:3]
    j0 = cpu_jiffies()
    time.sleep(1.0)
    idle_busy = machine_busy_pct(j0, cpu_jiffies())
    builds = subprocess.run(["sh", "-c", "ps -eo comm= | grep -cE '^(rustc|cargo|cc1|cc1plus|ld|pytest)$' || true"],
                            capture_output=True, text=True).stdout.strip()
    return {"cpus": os.cpu_count(), "cpu_model": cpu, "kernel": platform.release(),
            "python": platform.python_version(), "loadavg_at_start": load,
            "machine_busy_pct_before_start": idle_busy,
            "build_or_test_procs_at_start": int(builds or 0), "note": a.note}


def fmt_lat(s: dict) -> str:
    return (f"median {s['median_ms']:.3f}  p90 {s['p90_ms']:.3f}  p99 {s['p99_ms']:.3f}  "
            f"max {s['max_ms']:.3f} ms  (sent {s['sent']}, received {s['received']}, lost {s['lost']})")


def report_text(R: dict) -> str:
    L = []
    m = R["machine"]
    L.append("nav_correction_node ROS benchmark (scripts/bench_ros.py, issue 4)")
    L.append(f"date:      {R['date']}")
    L.append(f"command:   {R['command']}")
    L.append(f"node:      {R['node_binary']} (mtime {R['node_binary_mtime']})")
    L.append(f"isolation: {R['isolation']}")
    L.append(f"machine:   {m['cpus']} CPUs ({m['cpu_model']}), kernel {m['kernel']}, Python {m['python']}; "
             f"{m['note']}")
    L.append(f"           before start: loadavg {' '.join(m['loadavg_at_start'])}, machine "
             f"{m['machine_busy_pct_before_start']:.0f} % busy (of all cores) over 1 s, "
             f"{m['build_or_test_procs_at_start']} rustc/cargo/cc/ld/pytest processes running")
    if R.get("machine_busy_pct"):
        L.append("           machine busy during each section (all processes, % of all cores): "
                 + ", ".join(f"{k} {v:.0f} %" for k, v in R["machine_busy_pct"].items()))
    if R.get("python_costs"):
        pc = R["python_costs"]
        L.append(f"Python:    build InsSolution {pc['build_ins_us']:.0f} us, serialise {pc['serialize_ins_us']:.0f} us, "
                 f"deserialise InsSolution {pc['deserialize_ins_us']:.0f} us, CorrectedNavigation "
                 f"{pc['deserialize_corrected_us']:.0f} us (medians)")
    L.append(f"stamps:    INS stamps from {R['args']['stamp_base_s']} s on a microsecond grid (--stamp-base-s)")
    L.append("DDS:       Python side PyPI cyclonedds (navros, XCDR1), node ros2-client/RustDDS; all endpoints "
             f"reliable/volatile/keep-last {R['args']['qos_depth']}; loopback only")
    L.append("")
    if "latency" in R:
        lat = R["latency"]
        L.append("1. End-to-end latency, INS in -> /nav/corrected out, vs a Python DDS echo peer "
                 "(perf_counter_ns, same process, same run; node and echo interleaved half a period apart)")
        for v in ("ins_only", "with_gnss"):
            if v not in lat:
                continue
            x = lat[v]
            L.append(f"  [{v}] {x['rate_hz']:g} Hz INS" + (f" + {x['gnss_hz']:g} Hz GNSS" if x["gnss_hz"] else "")
                     + f", {x['warmup_s']:g} s warm-up + {x['measure_s']:g} s measured; achieved send "
                     f"{x['achieved_send_hz']:.1f} Hz")
            L.append(f"    node : {fmt_lat(x['node'])}")
            L.append(f"    echo : {fmt_lat(x['echo'])}")
            r = x["ratio_node_over_echo"]
            L.append(f"    node/echo: median {r['median']:.2f}, p99 {r['p99']:.2f};  /nav/odometry received for "
                     f"{x['odometry_received_of_measured']}/{x['node']['sent']}; /nav/error_estimate "
                     f"{x['error_estimates_received']}; node CPU {x['node_cpu_pct']:.1f} % of a core")
            pc = x["python_publish_call_ms"]
            L.append(f"    Python publish() call alone: median {pc['median']:.3f} ms, p99 {pc['p99']:.3f} ms; "
                     f"UDP counters {x['udp_delta']}")
            ok_med = x["node"]["median_ms"] <= 0.3
            ok_p99 = x["node"]["p99_ms"] <= 2.0
            L.append(f"    targets: median <= 0.3 ms {'MET' if ok_med else 'MISSED'}; "
                     f"p99 <= 2 ms {'MET' if ok_p99 else 'MISSED'}")
        L.append(f"  duplicates {lat['duplicates']}; discovery match {lat['discovery_match_s']:.2f} s")
        dc = _diag_counters(lat.get("diagnostics_last")) or {}
        if dc.get("ins_to_corrected_p50_us") is not None:
            L.append(f"  node-internal share (RustDDS datagram received -> /nav/corrected and /nav/odometry published, "
                     f"the node's own /diagnostics over its last 1 s period): p50 {dc['ins_to_corrected_p50_us']} us, "
                     f"p99 {dc['ins_to_corrected_p99_us']} us, max {dc['ins_to_corrected_max_us']} us")
        L.append("")
    for key, title in (("ramp", "2. INS rate ramp"), ("ramp_retry", "2b. first lossy rate again, deeper queues"),
                       ("ramp_echo", "2c. reference: the same senders and counter around the Python echo peer "
                                     "instead of the node (columns 'node' = echo)")):
        if key not in R:
            continue
        rp = R[key]
        L.append(f"{title} ({rp['senders']} sender process(es), /nav/corrected counter reader depth "
                 f"{rp['counter_reader_depth']}, node and sender depth {rp['qos_depth_node_and_senders']})")
        L.append("     rate    s    sent achieved  node got  corrected  lost  node CPU sender CPU counter CPU"
                 "  lat p50 / p99 / max ms   UDP rcvbuf err")
        for p in rp["rates"]:
            scpu = "+".join(f"{c:.0f}" for c in p["sender_cpu_pct"])
            L.append(f"  {p['rate_hz']:>7} {p['duration_s']:>4g} {p['sent']:>7} {p['achieved_send_hz']:>8.0f} "
                     f"{str(p.get('node_ins_received')):>9} {p['received']:>10} {p['lost']:>5} "
                     f"{p['node_cpu_pct']:>8.0f}% {scpu:>9}% {p['counter_cpu_pct']:>10.0f}%  "
                     f"{p['latency']['median_ms']:.3f} / {p['latency']['p99_ms']:.3f} / "
                     f"{p['latency']['max_ms']:.1f}   {p['udp_delta'].get('RcvbufErrors')}")
        for p in rp["rates"]:
            if p["lost"]:
                L.append(f"  {p['rate_hz']} Hz: lost message index ranges (of {p['planned']}): "
                         f"{p['lost_index_ranges'][:8]}{' …' if p['lost_index_ranges_total'] > 8 else ''}")
            worst = max(p["latency_per_second"], key=lambda b: b["max_ms"], default=None)
            if worst and worst["max_ms"] > 50:
                L.append(f"  {p['rate_hz']} Hz: latency per second (p50/max ms): " + ", ".join(
                    f"{b['p50_ms']:.1f}/{b['max_ms']:.0f}" for b in p["latency_per_second"][:20]))
        hl = rp["highest_lossless_achieved_hz"]
        L.append(f"  highest lossless rate with the sender keeping the rate: {rp['highest_lossless_at_kept_rate_hz']} Hz; "
                 + (f"lossless up to {hl:.0f} Hz achieved (target {rp['highest_lossless_hz']} Hz)" if hl else "none lossless")
                 + f"; first lossy target: {rp['first_lossy_hz']}")
        L.append(f"  node diagnostics at the end: {_diag_counters(rp.get('diagnostics_last'))}")
        L.append("  ('node got' = the node's own /diagnostics count of /ins/solution received in the phase)")
        L.append("")
    if "resources" in R:
        rs = R["resources"]
        L.append(f"3. Node resources at {rs['rates_hz']['ins']:g} Hz INS + {rs['rates_hz']['gnss']:g} Hz GNSS + "
                 f"{rs['rates_hz']['diss']:g} Hz DISS + {rs['rates_hz']['prec']:g} Hz precession, "
                 f"{rs['window_s']:.1f} s window after {rs['warmup_s']:g} s warm-up")
        L.append(f"  CPU  {rs['node_cpu_pct_of_one_core']:.2f} % of one core ({rs['node_cpu_s']:.2f} s utime+stime)")
        L.append(f"  RSS  idle {rs['rss_idle_mib']:.1f} MiB, mean {rs['rss_mean_mib']:.1f}, max "
                 f"{rs['rss_max_mib']:.1f}, end {rs['rss_end_mib']:.1f}; VmHWM {rs['hwm_end_mib']:.1f} MiB "
                 f"(target <= 40: {'MET' if rs['rss_target_met'] else 'MISSED'}); VmSize "
                 f"{rs['vmsize_end_mib']:.0f} MiB; threads {rs['threads']}")
        L.append(f"  sent {rs['sent_total']}; received /nav/corrected {rs['corrected_received_total']}, "
                 f"/nav/odometry {rs['odometry_received_total']}, /nav/error_estimate "
                 f"{rs['error_estimates_received_total']}")
        if rs.get("odometry_missing_ins_indices"):
            L.append(f"  INS messages (index in the run) without a /nav/odometry here: "
                     f"{rs['odometry_missing_ins_indices'][:20]}")
        if rs.get("corrected_missing_ins_indices"):
            L.append(f"  INS messages (index in the run) without a /nav/corrected here: "
                     f"{rs['corrected_missing_ins_indices'][:20]} (our reader depth {rs['corrected_reader_depth']}, "
                     f"longest gap between receptions {rs['corrected_max_receive_gap_ms']:.1f} ms)")
        L.append(f"  node diagnostics at the end: {_diag_counters(rs.get('diagnostics_last'))}")
        L.append("")
    L.append("Reading (computed from the numbers above):")
    pc = R.get("python_costs", {})
    if "latency" in R and pc:
        for v in ("ins_only", "with_gnss"):
            if v in R["latency"]:
                x = R["latency"][v]
                fixed = x["python_publish_call_ms"]["median"] + pc["deserialize_corrected_us"] / 1000
                L.append(f"  latency [{v}]: of the node path's median {x['node']['median_ms']:.3f} ms, the Python side "
                         f"alone costs ~{fixed:.3f} ms (publish() call {x['python_publish_call_ms']['median']:.3f} ms + "
                         f"deserialising CorrectedNavigation {pc['deserialize_corrected_us'] / 1000:.3f} ms), leaving "
                         f"~{x['node']['median_ms'] - fixed:.3f} ms for two loopback DDS hops and the node; the echo "
                         f"path pays Python twice more (take+deserialise {pc['deserialize_ins_us'] / 1000:.3f} ms and "
                         f"serialise+write in the echo peer)")
    for key in ("ramp", "ramp_retry"):
        if key not in R:
            continue
        for p in R[key]["rates"]:
            why = []
            if not p["sender_kept_rate"]:
                why.append(f"sender reached only {p['achieved_send_hz']:.0f} Hz (Python publish-bound"
                           f"{', machine saturated' if R['machine_busy_pct'].get(key, 0) > 85 else ''})")
            if p["lost"]:
                before = p["sent"] - (p.get("node_ins_received") or p["sent"])
                after = (p.get("node_ins_received") or p["sent"]) - p["received"]
                why.append(f"lost {p['lost']}: {before} before the node's task saw them (Cyclone writer -> RustDDS "
                           f"reader), {after} between the node and our counter")
            if p["latency"]["max_ms"] > 100:
                why.append(f"stalls up to {p['latency']['max_ms']:.0f} ms")
            if p.get("sender_publish_calls_over_10ms"):
                why.append(f"{p['sender_publish_calls_over_10ms']} sender publish() calls took > 10 ms (max "
                           f"{p['sender_publish_call_max_ms']:.0f} ms, {p['sender_publish_blocked_total_ms']:.0f} ms "
                           f"in all: descheduled, or the reliable writer waiting for acknowledgements)")
            if why:
                L.append(f"  {key} {p['rate_hz']} Hz (depth {R[key]['qos_depth_node_and_senders']}): " + "; ".join(why)
                         + f"; node CPU {p['node_cpu_pct']:.0f} % of a core")
    L.append("")
    L.append("Node stderr (WARN/ERROR lines, per run):")
    for sec in ("latency", "ramp", "ramp_retry", "resources"):  # (ramp_echo: no node)
        if sec in R:
            np_ = R[sec].get("node_process", {})
            L.append(f"  [{sec}] exit {np_.get('exit_code')}, {np_.get('warnings_errors_count')} warn/error "
                     f"lines of {np_.get('log_lines')}; {np_.get('shutdown_summary')}")
            for ln in np_.get("warnings_errors", [])[:8]:
                L.append(f"      {ln[:220]}")
    for n in R.get("notes", []):
        L.append(n)
    return "\n".join(L) + "\n"


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", default="latency,ramp,resources",
                    help="comma list of latency, ramp, resources (default: all)")
    ap.add_argument("--node", default=os.environ.get("NAV_NODE_BIN", DEFAULT_NODE), help="node binary")
    ap.add_argument("--qos-depth", type=int, default=10, help="keep-last depth of node and Python endpoints")
    ap.add_argument("--warmup-s", type=float, default=2.0)
    ap.add_argument("--drain-s", type=float, default=1.0, help="wait for stragglers after each phase")
    ap.add_argument("--latency-s", type=float, default=20.0)
    ap.add_argument("--latency-rate", type=float, default=200.0)
    ap.add_argument("--latency-gnss", choices=["both", "on", "off"], default="both",
                    help="INS only, INS + GNSS at --gnss-rate, or both sub-phases (default)")
    ap.add_argument("--gnss-rate", type=float, default=10.0)
    ap.add_argument("--ramp-rates", default="250:5,500:5,1000:60,2000,4000,8000",
                    help="INS rates, Hz, each optionally :seconds (else --ramp-s); in this order")
    ap.add_argument("--ramp-s", type=float, default=10.0)
    ap.add_argument("--ramp-continue", action="store_true", help="do not stop at the first lossy rate")
    ap.add_argument("--ramp-retry-depth", type=int, default=100,
                    help="rerun the first lossy rate on a fresh node with this qos_depth (0 = skip)")
    ap.add_argument("--ramp-retry-s", type=float, default=5.0)
    ap.add_argument("--ramp-echo-rates", default="1000",
                    help="also run these rates around the Python echo peer instead of the node (the pure-DDS "
                         "Python reference; stops at its first lossy rate; '' = skip)")
    ap.add_argument("--ramp-echo-s", type=float, default=5.0)
    ap.add_argument("--senders", type=int, default=1, help="INS sender processes in the ramp")
    ap.add_argument("--counter-depth", type=int, default=1000, help="depth of the ramp's /nav/corrected reader")
    ap.add_argument("--resources-s", type=float, default=30.0)
    ap.add_argument("--res-ins-rate", type=float, default=100.0)
    ap.add_argument("--res-reader-depth", type=int, default=0,
                    help="depth of the bench's /nav/corrected reader in the resources run (0 = --qos-depth)")
    ap.add_argument("--res-prec-rate", type=float, default=100.0)
    ap.add_argument("--stamp-base-s", default="1000",
                    help="first INS stamp, s, or 'wall' for the wall clock. Default 1000: the node's "
                         "estimator starts at t=0 and refuses steps longer than 3600 s, so wall-clock "
                         "stamps leave the filter refusing every step (see the report)")
    ap.add_argument("--out-prefix", default=DEFAULT_OUT, help="writes PREFIX.json and PREFIX.txt ('' = none)")
    ap.add_argument("--note", default="2 cores, shared/noisy machine (other builds and tests may run)")
    # internal roles
    ap.add_argument("--role", choices=["main", "echo", "sender"], default="main", help=argparse.SUPPRESS)
    ap.add_argument("--rate", type=float, help=argparse.SUPPRESS)
    ap.add_argument("--count", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--index", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--nsenders", type=int, default=1, help=argparse.SUPPRESS)
    ap.add_argument("--stamp-base-us", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--times-file", help=argparse.SUPPRESS)
    ap.add_argument("--topic", default="/ins/solution", help=argparse.SUPPRESS)
    ap.add_argument("--report-from", metavar="JSON",
                    help="only re-render the text report of a saved run (writes <out-prefix>.txt)")
    a = ap.parse_args(argv)

    if a.report_from:
        with open(a.report_from) as f:
            R = json.load(f)
        text = report_text(R) + f"total run time {R['total_s']:.0f} s\n"
        print(text)
        if a.out_prefix:
            with open(a.out_prefix + ".txt", "w") as f:
                f.write(text)
        return 0
    if a.role == "echo":
        return role_echo(a)
    if a.role == "sender":
        return role_sender(a)

    if not private_netns() and not os.environ.get("NAVROS_BENCH_HERMETIC"):
        env = dict(os.environ, NAVROS_BENCH_HERMETIC="1")
        env["PYTHONPATH"] = HERE + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        print("bench_ros: not in a private network namespace; re-running under navros.hermetic", file=sys.stderr)
        os.execvpe(sys.executable, [sys.executable, "-m", "navros.hermetic", "--", sys.executable,
                                    os.path.abspath(__file__), *argv], env)
    isolation = ("private network namespace (only lo)" if private_netns()
                 else f"loopback-pinned fallback, ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')}")

    if not os.path.exists(a.node):
        print(f"bench_ros: {a.node} missing: cargo build --release --bins (or --node PATH)", file=sys.stderr)
        return 2
    notes = []
    src_ros = os.path.join(ROOT, "src", "ros")
    if os.path.isdir(src_ros):
        newer = sorted(f for f in os.listdir(src_ros)
                       if os.path.getmtime(os.path.join(src_ros, f)) > os.path.getmtime(a.node))
        if newer:
            notes.append(f"NOTE: the node binary is older than src/ros/{{{','.join(newer)}}}: the measured binary "
                         f"may not be the current source")
            print(notes[-1], file=sys.stderr)
    def rate_spec(x):
        r, _, d = x.strip().partition(":")
        r = float(r) if "." in r else int(r)
        return (r, float(d)) if d else (r, a.ramp_s)
    a.ramp_rates = [rate_spec(x) for x in a.ramp_rates.split(",") if x.strip()]
    only = {x.strip() for x in a.only.split(",") if x.strip()}
    bad = only - {"latency", "ramp", "resources"}
    if bad:
        ap.error(f"--only: unknown {sorted(bad)}")

    R = {
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "command": " ".join(shlex.quote(x) for x in [os.environ.get("NAVROS_BENCH_COMMAND") or
                                                      "python3 scripts/bench_ros.py", *argv]),
        "node_binary": os.path.relpath(a.node, ROOT) if a.node.startswith(ROOT) else a.node,
        "node_binary_mtime": datetime.datetime.fromtimestamp(os.path.getmtime(a.node)).isoformat(timespec="seconds"),
        "isolation": isolation,
        "machine": machine_note(a),
        "args": {k: v for k, v in vars(a).items() if k not in ("role", "rate", "count", "index", "nsenders",
                                                                "stamp_base_us", "times_file")},
        "notes": notes,
    }
    t_all = time.monotonic()
    # stamps on a microsecond grid from --stamp-base-s (every section starts a fresh node)
    if a.stamp_base_s == "wall":
        base = time.time_ns() // 1000
    else:
        base = int(round(float(a.stamp_base_s) * 1e6))
    R["python_costs"] = python_costs()
    R["machine_busy_pct"] = {}
    sections = [("latency", bench_latency), ("ramp", bench_ramp), ("resources", bench_resources)]
    for i, (name, fn) in enumerate(sections):
        if name not in only:
            continue
        print(f"bench_ros: {i + 1}/3 {name} ...", file=sys.stderr, flush=True)
        j0 = cpu_jiffies()
        R[name] = fn(a, base)
        R["machine_busy_pct"][name] = machine_busy_pct(j0, cpu_jiffies())
        if name == "ramp" and a.ramp_retry_depth and R["ramp"].get("first_lossy_hz"):
            lossy = R["ramp"]["first_lossy_hz"]
            print(f"bench_ros: ramp: {lossy} Hz again with depth {a.ramp_retry_depth} ...", file=sys.stderr, flush=True)
            j0 = cpu_jiffies()
            R["ramp_retry"] = bench_ramp(a, base, rates=[(lossy, a.ramp_retry_s)], depth=a.ramp_retry_depth,
                                         label=f"ramp-depth{a.ramp_retry_depth}")
            R["machine_busy_pct"]["ramp_retry"] = machine_busy_pct(j0, cpu_jiffies())
        if name == "ramp" and a.ramp_echo_rates:
            rates = [int(x) for x in a.ramp_echo_rates.split(",") if x.strip()]
            print(f"bench_ros: ramp reference around the Python echo peer at {rates} Hz ...", file=sys.stderr, flush=True)
            j0 = cpu_jiffies()
            R["ramp_echo"] = bench_ramp(a, base, rates=rates, label="ramp-echo", target="echo")
            R["machine_busy_pct"]["ramp_echo"] = machine_busy_pct(j0, cpu_jiffies())
    R["total_s"] = time.monotonic() - t_all
    text = report_text(R) + f"total run time {R['total_s']:.0f} s\n"
    print(text)
    if a.out_prefix:
        os.makedirs(os.path.dirname(os.path.abspath(a.out_prefix)), exist_ok=True)
        with open(a.out_prefix + ".json", "w") as f:
            json.dump(R, f, indent=1, default=str)
        with open(a.out_prefix + ".txt", "w") as f:
            f.write(text)
        print(f"bench_ros: wrote {a.out_prefix}.json and .txt", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main() or 0)
