#!/usr/bin/env python3
"""Stress the RustDDS <-> real ROS 2 Jazzy (rclpy, Fast DDS) interop: does a real-rclpy reader ever
get nothing from, or stop hearing, a RustDDS writer? (issue 19, item 2; docs/silent_reader.md)

Each run happens in its own fresh network namespace (only `lo`, up) with its own /dev/shm, so
nothing leaves the machine and runs cannot meet. In it:

  - K busy loops (bounded with `timeout`), the load of two parallel pytest workers;
  - three real-rclpy reader participants, one process each, subscribed to every topic of the run:
      before  started (and its subscriptions created) before any writer,
      with    started together with the writers,
      after   started --late-s after the writers;
  - the writers: mode `sim`: nav_correction_node + platform_sim (config/demo.yaml, rate factor 5:
    INS at 500 Hz, as the echo test); mode `rclpy-pub`: nav_correction_node alone, fed by an rclpy
    publisher participant (INS 500 Hz, GNSS velocity 5 Hz, wall-clock stamps).

A run FAILS when, for any reader and any topic, the topic delivered nothing (`nothing`), or it
stopped: no sample for more than --gap-s while the writer was still publishing (`stopped`; the
tail from the last sample to the end of the reader's window counts too). A first sample later
than --late-s after both the reader and the writers were up is reported (`late`) and also counts.
Per run one line; at the end the failure rate and the command that reproduces it.

  --capture   tcpdump -i lo (inside the namespace) into <out>/run-NNN.pcap, kept only for failing
              runs; decode with `tshark -r F -Y rtps -V`.

Run as root (unshare) with the Jazzy venv's python (scripts/jazzy_env.sh builds it):

  sudo target/jazzy-venv/bin/python scripts/stress_interop.py --runs 30 --load 2 --mode sim \\
       --bin-dir /tmp/stress-bin --seconds 12

Knobs to test a fix: --fastdds-profile FILE (the Python side's FASTRTPS_DEFAULT_PROFILES_FILE),
--node-arg/--sim-arg (extra `-p k:=v` for the Rust nodes), --env K=V (for every process).
"""

from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import json
import os
import shlex
import signal
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPTS = os.path.join(ROOT, "scripts")
DEFAULT_PY = os.path.join(ROOT, "target", "jazzy-venv", "bin", "python")

SIM_TOPICS = {
    "/ins/solution": "nav_correction_msgs/msg/InsSolution",
    "/sim/truth": "nav_correction_msgs/msg/SimTruth",
    "/gnss/velocity": "geometry_msgs/msg/TwistWithCovarianceStamped",
    "/doppler/velocity": "nav_correction_msgs/msg/DopplerVelocity",
    "/gyro/precession_angles": "nav_correction_msgs/msg/PrecessionAngles",
    "/gnss/fix": "sensor_msgs/msg/NavSatFix",
    "/clock": "rosgraph_msgs/msg/Clock",
}
NODE_TOPICS = {
    "/nav/corrected": "nav_correction_msgs/msg/CorrectedNavigation",
    "/nav/odometry": "nav_msgs/msg/Odometry",
    "/nav/error_estimate": "nav_correction_msgs/msg/ErrorEstimate",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}
READERS = ("before", "with", "after")


# ------------------------------------------------------------------------------------------------
# namespace set-up (the few lines of navros.hermetic this needs, so its API may move freely)

def _isolate() -> None:
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    libc.mount.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_char_p, ctypes.c_ulong, ctypes.c_char_p]

    def check(rc, what):
        if rc != 0:
            e = ctypes.get_errno()
            raise OSError(e, f"{what}: {os.strerror(e)}")

    check(libc.unshare(0x40000000 | 0x00020000), "unshare(CLONE_NEWNET|CLONE_NEWNS)")
    check(libc.mount(b"none", b"/", None, 0x4000 | 0x40000, None), "mount --make-rprivate /")
    check(libc.mount(b"tmpfs", b"/dev/shm", b"tmpfs", 0x2 | 0x4, b"mode=1777"), "mount tmpfs /dev/shm")
    subprocess.run(["ip", "link", "set", "lo", "up"], check=True)
    links = subprocess.run(["ip", "-o", "link"], capture_output=True, text=True, check=True).stdout.split("\n")
    names = [l.split(":")[1].strip() for l in links if l.strip()]
    if names != ["lo"]:
        raise RuntimeError(f"namespace has interfaces {names}, want only lo")


def _rmw_env(env: dict, profile: str | None) -> dict:
    """What navros's rclpy backend sets before rclpy.init (loopback, UDPv4, synchronous, profile)."""
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")
    env.setdefault("RMW_FASTRTPS_PUBLICATION_MODE", "SYNCHRONOUS")
    env["FASTRTPS_DEFAULT_PROFILES_FILE"] = profile or os.path.join(SCRIPTS, "navros", "fastdds_profiles.xml")
    return env


# ------------------------------------------------------------------------------------------------
# reader participant (own process)

def _fastdds_verbosity(level: str) -> None:
    """eprosima::fastdds::dds::Log::SetVerbosity (Error 0, Warning 1, Info 2): Fast DDS's own
    warnings (e.g. EDP data from an unknown participant) on this process's stdout."""
    import glob
    import rclpy  # noqa: F401  (loads the venv's libfastrtps)
    libs = sorted(glob.glob(os.path.join(os.path.dirname(os.path.dirname(sys.executable)), "lib", "libfastrtps.so*")))
    if not libs:
        return
    lib = ctypes.CDLL(libs[0])
    getattr(lib, "_ZN8eprosima7fastdds3dds3Log12SetVerbosityENS2_4KindE")(ctypes.c_int({"warning": 1, "info": 2}[level]))

def reader_main(a) -> int:
    sys.path.insert(0, SCRIPTS)
    import navros  # the harness API the tests use (real rclpy backend)
    topics = json.loads(a.topics)
    t_start = time.monotonic()
    if a.fastdds_log != "error":
        _fastdds_verbosity(a.fastdds_log)
    navros.init()
    node = navros.create_node(f"stress_{a.name}")
    st = {t: dict(n=0, first=None, last=None, max_gap=0.0, gap_at=None, matched=None) for t in topics}

    def cb(topic):
        s = st[topic]

        def f(_m):
            now = time.monotonic()
            if s["last"] is not None and now - s["last"] > s["max_gap"]:
                s["max_gap"], s["gap_at"] = now - s["last"], s["last"]
            if s["first"] is None:
                s["first"] = now
            s["last"] = now
            s["n"] += 1
        return f

    subs = {t: node.create_subscription(ty, t, cb(t), qos_depth=a.reader_depth) for t, ty in topics.items()}
    t_ready = time.monotonic()
    open(a.out + ".ready", "w").close()
    # a reader that came up late (a slow start under load) still gets its whole window
    until = max(a.until, t_ready + a.window)
    max_turn, prev, next_check = 0.0, time.monotonic(), 0.0
    stalls = []                 # (start, length) of this loop's own pauses > 0.5 s: the test process, not DDS
    while True:
        now = time.monotonic()
        if now >= until:
            break
        if now - prev > 0.5:
            stalls.append((prev, now - prev))
        max_turn = max(max_turn, now - prev)
        prev = now
        if now >= next_check:
            next_check = now + 0.05
            for t, sub in subs.items():
                if st[t]["matched"] is None and sub.get_publisher_count() > 0:
                    st[t]["matched"] = now
        navros.spin_once(node, timeout_sec=0.02)
    end = time.monotonic()
    res = dict(name=a.name, t_start=t_start, t_ready=t_ready, end=end, max_turn=max_turn, stalls=stalls, topics=st,
               pub_count={t: s.get_publisher_count() for t, s in subs.items()})
    navros.shutdown()
    with open(a.out, "w") as f:
        json.dump(res, f)
    return 0


# ------------------------------------------------------------------------------------------------
# rclpy publisher feeding the node (mode rclpy-pub)

def publisher_main(a) -> int:
    sys.path.insert(0, SCRIPTS)
    import navros
    navros.init()
    node = navros.create_node("stress_pub")
    Ins = navros.get_message("nav_correction_msgs/msg/InsSolution")
    Tw = navros.get_message("geometry_msgs/msg/TwistWithCovarianceStamped")
    V = navros.get_message("geometry_msgs/msg/Vector3")
    Time = navros.get_message("builtin_interfaces/msg/Time")
    Header = navros.get_message("std_msgs/msg/Header")
    ins = node.create_publisher(Ins, "/ins/solution", qos_depth=1000)
    gnss = node.create_publisher(Tw, "/gnss/velocity", qos_depth=1000)

    def hdr(t, frame):
        s = int(t)
        return Header(stamp=Time(sec=s, nanosec=min(999_999_999, int((t - s) * 1e9))), frame_id=frame)

    navros.spin_until(node, lambda: ins.get_subscription_count() > 0 and gnss.get_subscription_count() > 0, 15.0)
    dt, k, sent = 1.0 / a.rate, 0, [0, 0]
    t0 = time.monotonic()
    cov = [0.0] * 36
    for i in range(3):
        cov[i * 7] = 0.01
        cov[(i + 3) * 7] = 1e6
    while time.monotonic() < a.until:
        due = t0 + k * dt
        now = time.monotonic()
        if now < due:
            navros.spin_once(node, timeout_sec=min(due - now, 0.01))
            continue
        t = time.time()
        m = Ins(header=hdr(t, "map"), latitude=0.97, longitude=0.65, altitude=150.0,
                velocity=V(x=10.0 + 0.5, y=0.3, z=0.0), specific_force=V(x=0.0, y=0.0, z=9.81),
                roll=0.0, pitch=0.0, yaw=0.0, platform_rate=V(x=0.0, y=0.0, z=0.0))
        ins.publish(m)
        sent[0] += 1
        if k % max(1, int(a.rate / 5)) == 0:
            g = Tw()
            g.header = hdr(t, "map")
            g.twist.twist.linear = V(x=10.0, y=0.0, z=0.0)
            g.twist.covariance = cov
            gnss.publish(g)
            sent[1] += 1
        k += 1
    print(json.dumps(dict(ins=sent[0], gnss=sent[1])), flush=True)
    navros.shutdown()
    return 0


# ------------------------------------------------------------------------------------------------
# one run, inside its namespace

def _snmp() -> dict:
    lines = open("/proc/net/snmp").read().split("\n")
    udp = [l.split()[1:] for l in lines if l.startswith("Udp:")]
    return dict(zip(udp[0], map(int, udp[1]))) if len(udp) == 2 else {}


def _start(cmd, log, env):
    return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True)


def _stop(p, sig=signal.SIGINT, t=4.0):
    if p is None or p.poll() is not None:
        return
    try:
        p.send_signal(sig)
        p.wait(t)
    except subprocess.TimeoutExpired:
        try:
            os.killpg(p.pid, signal.SIGKILL)     # its own session (start_new_session): it and its children
        except ProcessLookupError:
            pass
        p.wait(3)


def child_main(a) -> int:
    _isolate()
    rd = a.run_dir
    os.makedirs(rd, exist_ok=True)
    env = _rmw_env(dict(os.environ), a.fastdds_profile)
    env.pop("ROS_DOMAIN_ID", None)
    for kv in a.env:
        k, v = kv.split("=", 1)
        env[k] = v
    env["RUST_LOG"] = env.get("RUST_LOG", "warn")
    procs = []
    info = dict(snmp0=_snmp())
    tcpdump = None
    if a.capture:
        tcpdump = _start(["tcpdump", "-i", "lo", "-U", "-n", "-s", "0", "-w", os.path.join(rd, "run.pcap"), "udp"],
                         open(os.path.join(rd, "tcpdump.log"), "w"), env)
        t_up = time.monotonic() + 3
        while not os.path.exists(os.path.join(rd, "run.pcap")) and time.monotonic() < t_up:
            time.sleep(0.02)                    # tcpdump has opened lo
    # self-bounded (no `timeout` wrapper, whose child outlives a kill of it), and killed by group
    busy = f"import time\nend = time.monotonic() + {2 * a.seconds + a.late_s + 30:.0f}\nwhile time.monotonic() < end: pass"
    loads = [_start([sys.executable, "-c", busy], subprocess.DEVNULL, env) for _ in range(a.load)]
    procs += loads
    topics = dict(SIM_TOPICS if a.mode == "sim" else {}, **NODE_TOPICS)
    me = os.path.abspath(__file__)
    demo = os.path.join(ROOT, "config", "demo.yaml")

    def reader(name, until):
        out = os.path.join(rd, f"reader-{name}.json")
        log = open(os.path.join(rd, f"reader-{name}.log"), "w")
        p = subprocess.Popen([sys.executable, me, "--reader", "--name", name, "--topics", json.dumps(topics),
                              "--until", repr(until), "--out", out, "--reader-depth", str(a.reader_depth),
                              "--window", str(a.seconds), "--fastdds-log", a.fastdds_log],
                             stdout=log, stderr=subprocess.STDOUT, env=env, text=True, start_new_session=True)
        return p

    horizon = a.seconds + a.late_s + 2.0       # wall seconds the writers must keep publishing
    writers_at_est = time.monotonic() + 3.0
    r_before = reader("before", writers_at_est + horizon)
    ready = os.path.join(rd, "reader-before.json.ready")
    t_give_up = time.monotonic() + 60
    while not os.path.exists(ready) and r_before.poll() is None and time.monotonic() < t_give_up:
        time.sleep(0.05)                        # its subscriptions exist
    t_w = time.monotonic()
    until = t_w + a.late_s + a.seconds
    r_with = reader("with", until)
    node_args = ["--ros-args", "-r", "__node:=nav_correction_node"]
    if a.mode == "sim":
        node_args += ["--params-file", demo]
    else:
        node_args += ["-p", "qos_depth:=1000", "-p", "use_sim_time:=false"]
    for x in a.node_arg:
        node_args += ["-p", x]
    node = _start([os.path.join(a.bin_dir, "nav_correction_node"), *node_args], open(os.path.join(rd, "node.log"), "w"), env)
    procs.append(node)
    if a.mode == "sim":
        rf = 5.0
        sim_args = ["--ros-args", "-r", "__node:=platform_sim", "--params-file", demo, "-p", f"rate_factor:={rf}",
                    "-p", f"duration_s:={(horizon + 30) * rf}", "-p", "wait_for_subscriber_s:=10.0"]
        for x in a.sim_arg:
            sim_args += ["-p", x]
        writer = _start([os.path.join(a.bin_dir, "platform_sim"), *sim_args], open(os.path.join(rd, "sim.log"), "w"), env)
    else:
        writer = subprocess.Popen([sys.executable, me, "--publisher", "--until", repr(t_w + horizon + 1.0), "--rate", "500"],
                                  stdout=open(os.path.join(rd, "pub.out"), "w"), stderr=open(os.path.join(rd, "pub.log"), "w"),
                                  env=env, text=True, start_new_session=True)
    procs.append(writer)
    time.sleep(max(0.0, t_w + a.late_s - time.monotonic()))
    r_after = reader("after", until)
    time.sleep(max(0.0, until - 1.0 - time.monotonic()))
    info["ss"] = subprocess.run(["ss", "-uamnp"], capture_output=True, text=True).stdout
    readers = {"before": r_before, "with": r_with, "after": r_after}
    for p in readers.values():
        try:
            p.wait(max(5.0, until + horizon - time.monotonic() + 10))
        except subprocess.TimeoutExpired:
            p.kill()
    info["node_alive"] = node.poll() is None
    # the rclpy publisher ends by design at --until (before the readers do); it must have ended well
    info["writer_alive"] = writer.poll() is None or (a.mode == "rclpy-pub" and writer.returncode == 0)
    info["snmp1"] = _snmp()
    _stop(writer)
    _stop(node)
    for p in loads:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        p.wait(3)
    if tcpdump is not None:
        _stop(tcpdump, signal.SIGINT)           # tcpdump -U flushes what it has on SIGINT
    info["t_writers"] = t_w
    info["until"] = until
    res = {}
    for n in READERS:
        try:
            res[n] = json.load(open(os.path.join(rd, f"reader-{n}.json")))
        except Exception as e:
            res[n] = dict(error=repr(e))
    info["readers"] = res
    with open(os.path.join(rd, "run.json"), "w") as f:
        json.dump(info, f)
    return 0


# ------------------------------------------------------------------------------------------------
# judging

def judge(info: dict, gap_s: float, late_s: float) -> list:
    """Problems of one run: [(reader, topic, kind, detail)]."""
    probs = []
    t_w = info["t_writers"]
    for name, r in info["readers"].items():
        if "error" in r:
            probs.append((name, "*", "reader-died", r["error"]))
            continue
        up = max(r["t_ready"], t_w)
        for t, s in r["topics"].items():
            if s["n"] == 0:
                probs.append((name, t, "nothing", f"matched={'no' if s['matched'] is None else round(s['matched'] - up, 2)}"
                                                   f" pubs={r['pub_count'][t]}"))
                continue
            tail = r["end"] - s["last"]
            stalled = sum(l for _, l in r.get("stalls", []))
            if (s["max_gap"] > gap_s or tail > gap_s) and max(s["max_gap"], tail) - stalled <= gap_s:
                probs.append((name, t, "reader-stall", f"gap={max(s['max_gap'], tail):.2f}s, the reader's own loop stalled "
                                                       f"{stalled:.2f}s (the test process, not DDS)"))
            elif s["max_gap"] > gap_s or tail > gap_s:
                where = round((s["gap_at"] or s["last"]) - t_w, 2) if s["max_gap"] >= tail else round(s["last"] - t_w, 2)
                probs.append((name, t, "stopped", f"gap={max(s['max_gap'], tail):.2f}s at t={where}s n={s['n']}"))
            first = s["first"] - up
            if first > late_s:
                probs.append((name, t, "late", f"first={first:.2f}s matched="
                                                f"{'no' if s['matched'] is None else round(s['matched'] - up, 2)}s n={s['n']}"))
    return probs


def _slowest_first(r: dict, t_w: float) -> str:
    if "topics" not in r:
        return "-"
    up = max(r["t_ready"], t_w)
    f = [s["first"] - up for s in r["topics"].values() if s["first"] is not None]
    return f"{max(f):.1f}s" if f else "none"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--load", type=int, default=2, help="busy-loop processes per run (bounded in time)")
    ap.add_argument("--mode", choices=("sim", "rclpy-pub"), default="sim")
    ap.add_argument("--capture", action="store_true", help="tcpdump -i lo per run, kept for failing runs")
    ap.add_argument("--seconds", type=float, default=12.0, help="reader window after the late reader joins")
    ap.add_argument("--late-s", type=float, default=3.0, help="the 'after' reader starts this long after the writers")
    ap.add_argument("--gap-s", type=float, default=3.0, help="a silence longer than this is 'stopped'")
    ap.add_argument("--first-s", type=float, default=6.0, help="a first sample later than this is 'late'")
    ap.add_argument("--bin-dir", default=os.environ.get("NAVC_BIN_DIR") or os.path.join(ROOT, "target", "release"))
    ap.add_argument("--out", default="/tmp/stress-interop")
    ap.add_argument("--reader-depth", type=int, default=100)
    ap.add_argument("--fastdds-profile", default=None)
    ap.add_argument("--node-arg", action="append", default=[], help="extra -p k:=v for nav_correction_node")
    ap.add_argument("--sim-arg", action="append", default=[], help="extra -p k:=v for platform_sim")
    ap.add_argument("--env", action="append", default=[], help="K=V for every process of a run")
    ap.add_argument("--tag", default="")
    ap.add_argument("--fastdds-log", choices=("error", "warning", "info"), default="warning",
                    help="Fast DDS log verbosity in the readers (their logs in the run directory)")
    ap.add_argument("--window", type=float, default=12.0, help=argparse.SUPPRESS)
    # internal roles
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--run-dir", help=argparse.SUPPRESS)
    ap.add_argument("--reader", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--publisher", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--name", help=argparse.SUPPRESS)
    ap.add_argument("--topics", help=argparse.SUPPRESS)
    ap.add_argument("--until", type=float, help=argparse.SUPPRESS)
    ap.add_argument("--rate", type=float, default=500.0, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.reader:
        return reader_main(a)
    if a.publisher:
        return publisher_main(a)
    if a.child:
        return child_main(a)

    a.bin_dir = os.path.abspath(a.bin_dir)
    for b in ("nav_correction_node", "platform_sim"):
        if not os.path.exists(os.path.join(a.bin_dir, b)):
            print(f"{a.bin_dir}/{b} missing (--bin-dir)", file=sys.stderr)
            return 2
    stamp = time.strftime("%H%M%S") + (f"-{a.tag}" if a.tag else "")
    out = os.path.join(a.out, stamp)
    os.makedirs(out, exist_ok=True)
    cmd = " ".join(shlex.quote(x) for x in [sys.executable, os.path.abspath(__file__), *sys.argv[1:]])
    print(f"stress_interop: {a.runs} runs, mode {a.mode}, load {a.load}, {a.seconds} s each; results in {out}", flush=True)
    fails, t_all = 0, time.monotonic()
    kinds = {}
    for i in range(a.runs):
        rd = os.path.join(out, f"run-{i:03d}")
        child = [sys.executable, os.path.abspath(__file__), "--child", "--run-dir", rd]
        for k in ("load", "mode", "seconds", "late_s", "bin_dir", "reader_depth", "fastdds_log"):
            child += [f"--{k.replace('_', '-')}", str(getattr(a, k))]
        if a.capture:
            child.append("--capture")
        if a.fastdds_profile:
            child += ["--fastdds-profile", os.path.abspath(a.fastdds_profile)]
        for x in a.node_arg:
            child += ["--node-arg", x]
        for x in a.sim_arg:
            child += ["--sim-arg", x]
        for x in a.env:
            child += ["--env", x]
        t0 = time.monotonic()
        cp = subprocess.run(child, capture_output=True, text=True, timeout=a.seconds + a.late_s + 120)
        try:
            info = json.load(open(os.path.join(rd, "run.json")))
        except Exception:
            fails += 1
            print(f"run {i:3d}  ERROR  rc={cp.returncode} {cp.stderr[-600:]}", flush=True)
            continue
        allp = judge(info, a.gap_s, a.first_s)
        probs = [p for p in allp if p[2] != "reader-stall"]
        stalls_only = [p for p in allp if p[2] == "reader-stall"]
        du = {k: info["snmp1"].get(k, 0) - info["snmp0"].get(k, 0) for k in ("InDatagrams", "RcvbufErrors", "InErrors", "SndbufErrors")}
        if probs:
            fails += 1
            for p in probs:
                kinds[p[2]] = kinds.get(p[2], 0) + 1
        elif a.capture:
            try:
                os.remove(os.path.join(rd, "run.pcap"))
            except OSError:
                pass
        verdict = "FAIL" if probs else "ok  "
        turns = " ".join(f"{n}:{r.get('max_turn', 0):.2f}" for n, r in info["readers"].items())
        firsts = " ".join(f"{n}:{_slowest_first(r, info['t_writers'])}" for n, r in info["readers"].items())
        print(f"run {i:3d}  {verdict} {time.monotonic() - t0:5.1f}s  udp in={du['InDatagrams']} rcvbuf_err={du['RcvbufErrors']} "
              f"in_err={du['InErrors']} sndbuf_err={du['SndbufErrors']}  slowest first sample {firsts}  max spin turn {turns}"
              f"{'' if info['node_alive'] and info['writer_alive'] else '  WRITER EXITED EARLY'}", flush=True)
        for p in probs:
            print(f"          {p[0]:6s} {p[1]:24s} {p[2]:8s} {p[3]}", flush=True)
        if probs:
            for n in READERS:
                try:
                    lines = [l.strip() for l in open(os.path.join(rd, f"reader-{n}.log")) if "[" in l]
                except OSError:
                    lines = []
                for l in sorted(set(lines))[:4]:
                    print(f"          fastdds {n}: {l[:200]}", flush=True)
        if stalls_only:
            print(f"          (not counted: {len(stalls_only)} gaps of readers whose own loop stalled, e.g. "
                  f"{stalls_only[0][0]} {stalls_only[0][1]} {stalls_only[0][3]})", flush=True)
    print(f"\nfailure rate: {fails}/{a.runs} = {100.0 * fails / max(1, a.runs):.0f} %  ({kinds or 'no problems'})  "
          f"in {time.monotonic() - t_all:.0f} s", flush=True)
    print(f"reproduce: sudo {cmd}", flush=True)
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main())
