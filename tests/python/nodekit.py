"""The one harness of the node integration tests: binaries, node processes, the topic/type table,
the player (edits, marks, depth as options), collectors. The judges are in judges.py (re-exported
here for brevity); the fault cases' "fly a flight through a fresh node" is faultkit.fly.

Everything here runs inside the child that `navros.hermetic.run_in_netns` forks into a fresh network
namespace, so the node, the simulator and the Python peers see only `lo`.
"""

from __future__ import annotations

import bisect
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from typing import Dict, List, Optional

import navros
from judges import diag_values, gaps, horizontal_errors, level_of, stamp_of  # noqa: F401  (one place: judges.py)

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN_DIR = os.environ.get("NAVC_BIN_DIR") or os.path.join(ROOT, "target", "release")


def binary(name: str) -> str:
    path = os.path.join(BIN_DIR, name)
    if not os.path.exists(path):
        raise RuntimeError(f"{path} missing: build it first (cargo build --bins) or set NAVC_BIN_DIR")
    return path


_STARTED: List["NodeProcess"] = []


def reaped(fn):
    """Run a test body and kill whatever node processes it left running, even when it fails (the
    hermetic child exits with os._exit, so atexit handlers would not run)."""
    import functools

    @functools.wraps(fn)
    def wrapper(*a, **kw):
        try:
            return fn(*a, **kw)
        finally:
            for p in _STARTED:
                if p.proc.poll() is None:
                    p.proc.kill()
                    p.proc.wait()
            _STARTED.clear()
    return wrapper


class NodeProcess:
    """A Rust node as a subprocess; stderr goes to a file we can read back."""

    def __init__(self, exe: str, ros_args: List[str], env: Optional[Dict[str, str]] = None):
        self.log = tempfile.NamedTemporaryFile(prefix=os.path.basename(exe) + "-", suffix=".log", delete=False)
        e = dict(os.environ)
        e.update(env or {})
        self.proc = subprocess.Popen([binary(exe), "--ros-args", *ros_args], stdout=self.log, stderr=subprocess.STDOUT, env=e)
        _STARTED.append(self)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, sig=signal.SIGINT, timeout_s: float = 5.0) -> float:
        """Signal and wait; returns the seconds it took to exit."""
        t0 = time.monotonic()
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
                raise AssertionError(f"{self.proc.args[0]} did not exit within {timeout_s} s of {sig!r}:\n{self.output()}")
        return time.monotonic() - t0

    def output(self) -> str:
        with open(self.log.name, encoding="utf-8", errors="replace") as f:
            return f.read()


def time_msg(t: float):
    Time = navros.get_message("builtin_interfaces/msg/Time")
    sec = math.floor(t)
    ns = int(round((t - sec) * 1e9))
    if ns >= 1_000_000_000:
        sec, ns = sec + 1, ns - 1_000_000_000
    return Time(sec=int(sec), nanosec=ns)


def header(t: float, frame: str):
    Header = navros.get_message("std_msgs/msg/Header")
    return Header(stamp=time_msg(t), frame_id=frame)


def vec3(v):
    V = navros.get_message("geometry_msgs/msg/Vector3")
    return V(x=float(v[0]), y=float(v[1]), z=float(v[2]))


# The builders cast every value to its field's type: real rclpy messages are type-strict (a
# float64 field refuses an int, a fixed array wants its exact length).

def ins_msg(r: dict, t: Optional[float] = None):
    Ins = navros.get_message("nav_correction_msgs/msg/InsSolution")
    return Ins(header=header(r["t_s"] if t is None else t, "map"), latitude=float(r["lat_rad"]), longitude=float(r["lon_rad"]),
               altitude=float(r["alt_m"]), velocity=vec3(r["vel_enu_mps"]), specific_force=vec3(r["specific_force_enu_mps2"]),
               roll=float(r["roll_rad"]), pitch=float(r["pitch_rad"]), yaw=float(r["yaw_rad"]), platform_rate=vec3(r["platform_rate_rps"]))


def gnss_msg(r: dict, t: Optional[float] = None):
    Tw = navros.get_message("geometry_msgs/msg/TwistWithCovarianceStamped")
    m = Tw()
    m.header = header(r["stamp_s"] if t is None else t, "map")
    m.twist.twist.linear = vec3(r["vel_enu_mps"])
    cov = [0.0] * 36
    c = r["covariance_m2ps2"]
    for i in range(3):
        for j in range(3):
            cov[i * 6 + j] = float(c[i * 3 + j])
        cov[(i + 3) * 7] = 1e6
    m.twist.covariance = cov
    return m


def diss_msg(r: dict, t: Optional[float] = None):
    D = navros.get_message("nav_correction_msgs/msg/DopplerVelocity")
    return D(header=header(r["stamp_s"] if t is None else t, "base_link"), ground_speed=float(r["ground_speed_mps"]),
             drift_angle=float(r["drift_angle_rad"]), ground_speed_variance=float(r["speed_std_mps"]) ** 2,
             drift_angle_variance=float(r["drift_angle_std_rad"]) ** 2)


def precession_msg(r: dict):
    P = navros.get_message("nav_correction_msgs/msg/PrecessionAngles")
    a = r["angles_rad"]
    return P(header=header(r["t_s"], "base_link"), delta=float(a[0]), lambda_angle=float(a[1]), theta=float(a[2]))


def fix_msg(r: dict, t: Optional[float] = None):
    F = navros.get_message("sensor_msgs/msg/NavSatFix")
    m = F()
    m.header = header(r["stamp_s"] if t is None else t, "gnss")
    m.latitude, m.longitude, m.altitude = math.degrees(r["lat_rad"]), math.degrees(r["lon_rad"]), float(r["alt_m"])
    m.position_covariance = [float(x) for x in r["position_covariance_m2"]]
    m.position_covariance_type = int(r["position_covariance_type"])
    return m


BUILD = {"gnss_fix": fix_msg, "ins": ins_msg, "gnss_velocity": gnss_msg, "diss": diss_msg, "precession": precession_msg}


def simulate(duration_s: float, scenario_overrides: Optional[dict] = None, scenario: str = "manoeuvres") -> str:
    """A simulator log (`navc simulate`) of `scenario` with overrides merged into its YAML; returns the path."""
    import yaml
    with open(os.path.join(ROOT, "config", "scenarios", f"{scenario}.yaml"), encoding="utf-8") as f:
        sc = yaml.safe_load(f)

    def merge(a, b):
        for k, v in b.items():
            if isinstance(v, dict) and isinstance(a.get(k), dict):
                merge(a[k], v)
            else:
                a[k] = v

    merge(sc, scenario_overrides or {})
    d = tempfile.mkdtemp(prefix="navc-test-")
    path = os.path.join(d, "scenario.yaml")
    with open(path, "w", encoding="utf-8") as f:
        yaml.safe_dump(sc, f)
    out = os.path.join(d, "log.jsonl")
    navc = binary("navc")
    subprocess.run([navc, "simulate", "--scenario", path, "--duration", str(duration_s), "--out", out], check=True,
                   capture_output=True)
    return out


def read_log(path: str) -> List[dict]:
    with open(path, encoding="utf-8") as f:
        next(f)  # header
        return [json.loads(line) for line in f]


def publishers_matched(node, subs, timeout_s: float = 20.0) -> bool:
    """Wait until each of `subs` has matched a publisher: what a node writes before that is lost
    (volatile), and a Fast DDS subscription can match seconds after a RustDDS node's."""
    return navros.spin_until(node, lambda: all(s.get_publisher_count() > 0 for s in subs), timeout_s)


class Collector:
    """Subscriptions to the node's outputs, keeping every message with its arrival time. The
    readers keep the last `depth`: what arrives while this process does not spin beyond that is
    lost (1000 is 2.5 s of a 4x flight's 400 Hz output)."""

    def __init__(self, node, topics: Dict[str, str], depth: int = 1000):
        self.msgs: Dict[str, list] = {t: [] for t in topics}
        self.subs = [node.create_subscription(ty, t, self._cb(t), qos_depth=depth) for t, ty in topics.items()]

    def _cb(self, topic):
        def cb(m):
            self.msgs[topic].append((time.monotonic(), m))
        return cb

    def matched(self, node, timeout_s: float = 20.0) -> bool:
        """Wait until every subscription has matched a publisher (`publishers_matched`)."""
        return publishers_matched(node, self.subs, timeout_s)

    def count(self, topic: str) -> int:
        return len(self.msgs[topic])

    def last(self, topic: str):
        return self.msgs[topic][-1][1] if self.msgs[topic] else None


class ForeignPublisher:
    """A publisher in a DDS participant of its own (another box on the network): a node of a
    second rclpy Context. One participant holds one type per topic name, so this is also how a
    test puts a second type on a topic."""

    def __init__(self, type_name: str, topic: str, depth: int = 200, name: str = "foreign"):
        import rclpy
        from rclpy.context import Context
        from navros import _rclpy
        dom = os.environ.get("ROS_DOMAIN_ID")
        self.msg_type = navros.get_message(type_name)
        self._ctx = Context()
        rclpy.init(context=self._ctx, domain_id=int(dom) if dom else None)
        self._node = rclpy.create_node(name, context=self._ctx)
        self._pub = self._node.create_publisher(self.msg_type, topic, _rclpy.qos(depth))

    def publish(self, m):
        self._pub.publish(m)

    def get_subscription_count(self) -> int:
        return self._pub.get_subscription_count()

    def close(self):
        self._node.destroy_node()
        self._ctx.try_shutdown()
        self._pub = None


def wait_fresh_diagnostics(node, col: "Collector", timeout_s: float, topic: str = "/diagnostics") -> bool:
    """Spin until /diagnostics has a report the node made after now: stamped (system clock, as a
    node not on sim time stamps it) later than this call, or else two more reports (one may have
    been on its way already). Either way the last report then counts everything the node had
    taken before this call. The stamp rule ends the wait at the next report instead of the second."""
    t_now = time.time()
    msgs = col.msgs[topic]
    n0 = len(msgs)
    return navros.spin_until(node, lambda: len(msgs) >= n0 + 2 or any(stamp_of(m) > t_now for _, m in msgs[n0:]), timeout_s)


# ------------------------------------------------------------------------------------------------
# the one topic/type table (the node's defaults, docs/ros.md "Topics")

# sensor inputs by simulator-log record kind: (type, topic)
INPUTS = {
    "ins": ("nav_correction_msgs/msg/InsSolution", "/ins/solution"),
    "gnss_velocity": ("geometry_msgs/msg/TwistWithCovarianceStamped", "/gnss/velocity"),
    "diss": ("nav_correction_msgs/msg/DopplerVelocity", "/doppler/velocity"),
    "precession": ("nav_correction_msgs/msg/PrecessionAngles", "/gyro/precession_angles"),
    "gnss_fix": ("sensor_msgs/msg/NavSatFix", "/gnss/fix"),
}

# the node's outputs: topic -> type
OUTPUTS = {
    "/nav/corrected": "nav_correction_msgs/msg/CorrectedNavigation",
    "/nav/odometry": "nav_msgs/msg/Odometry",
    "/nav/error_estimate": "nav_correction_msgs/msg/ErrorEstimate",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}

# what platform_sim adds: topic -> type
SIM_OUTPUTS = {
    "/sim/truth": "nav_correction_msgs/msg/SimTruth",
    "/clock": "rosgraph_msgs/msg/Clock",
}

# every topic the node and the simulator speak: topic -> type
ALL_TOPICS = {**{t: ty for ty, t in INPUTS.values()}, **OUTPUTS, **SIM_OUTPUTS}

# a visible INS error: initial velocity error and misalignment (the flights of the node tests)
def plain(od):
    """message_to_ordereddict of a real rclpy message as JSON-able data: a byte field (rclpy
    gives bytes of length 1) as its int."""
    if isinstance(od, dict):
        return {k: plain(v) for k, v in od.items()}
    if isinstance(od, list):
        return [plain(v) for v in od]
    if isinstance(od, (bytes, bytearray)) and len(od) == 1:
        return od[0]
    return od


# A DiagnosticArray as message fields, with the edge cases a round trip must keep (an empty status).
DIAG_SAMPLE = {
    "header": {"stamp": {"sec": 5, "nanosec": 6}, "frame_id": ""},
    "status": [
        {"level": 1, "name": "nav_correction: estimator", "message": "window shrunk",
         "hardware_id": "ins0", "values": [{"key": "nis", "value": "2.25"},
                                           {"key": "window", "value": "40"}]},
        {"level": 0, "name": "empty", "message": "", "hardware_id": "", "values": []},
    ],
}
BIG_ERRORS = {"ins_errors": {"initial_velocity_error_mps": [0.8, -0.6], "initial_angles_rad": [3e-4, -2e-4, 2e-3]}}

# the record kinds a player publishes unless told otherwise
PLAYED = ("ins", "gnss_velocity", "diss", "precession")


def message(r: dict):
    """The message of a simulator-log sensor record (by its kind)."""
    return BUILD[r["kind"]](r)


class Marks:
    """System time (time.time(), the clock the node stamps /diagnostics with when use_sim_time is
    false) at which the player published the record of each log time (INS only)."""

    def __init__(self):
        self.t: List[float] = []
        self.wall: List[float] = []

    def add(self, t: float, wall: float):
        self.t.append(t)
        self.wall.append(wall)

    def wall_at(self, t: float) -> float:
        i = bisect.bisect_left(self.t, t)
        return self.wall[min(i, len(self.wall) - 1)]

    def as_lists(self):
        return list(self.t), list(self.wall)


class Player:
    """The one player: plays simulator-log records onto the sensor topics at `rate_factor` × the
    log's time. Options: `kinds` (which sensors get a publisher, default PLAYED), `depth` (the
    writers' keep-last: a reliable writer drops unacknowledged samples once its history is full,
    so it bounds how long the node's receive path may stall), `prefix` (of the INS topic).
    `pub` maps each kind (or any key a test adds) to its publisher; `sent` counts per key."""

    def __init__(self, node, depth: int = 50, prefix: str = "", kinds=PLAYED):
        self.pub = {k: node.create_publisher(INPUTS[k][0], (prefix if k == "ins" else "") + INPUTS[k][1], qos_depth=depth)
                    for k in kinds}
        self.sent = {k: 0 for k in self.pub}

    @property
    def pubs(self) -> dict:
        return self.pub

    def wait_matched(self, node, col: Optional["Collector"] = None, timeout_s: float = 15.0) -> bool:
        """Every publisher sees a subscription (the node's), and every subscription of `col` a publisher."""
        subs = col.subs if col is not None else []
        return navros.spin_until(node, lambda: all(p.get_subscription_count() > 0 for p in self.pub.values())
                                 and all(s.get_publisher_count() > 0 for s in subs), timeout_s)

    def message(self, r: dict):
        return message(r) if r["kind"] in BUILD else None

    def play(self, node, records, rate_factor: float, *, edit=None, t_from: float = -1.0, t_to: float = 1e18, kinds=None,
             marks: Optional[Marks] = None, on_tick=None) -> dict:
        """Publish the records of `kinds` (default: every kind with a publisher) whose time is in
        [t_from, t_to), GNSS at its availability time. `edit(r)` returns what to publish instead:
        a list of (publisher key, record dict or message); [] drops the record. `marks` records
        the system time each INS record went out; `on_tick(t)` runs after each INS. Returns
        `sent` (counts per publisher key, accumulated over plays)."""
        before = (lambda k, t: marks.add(t, time.time()) if k == "ins" else None) if marks is not None else None
        after = (lambda k, t: on_tick(t) if k == "ins" else None) if on_tick is not None else None
        return play_records(node, self.pub, records, rate_factor, edit=edit, t_from=t_from, t_to=t_to,
                            kinds=[k for k in self.pub if k in BUILD] if kinds is None else kinds, sent=self.sent, build=message,
                            before_publish=before, after_publish=after)


def available_s(r: dict) -> float:
    """When the player publishes a sensor record, in log time: its `available_s` (GNSS at its
    latency), else its stamp."""
    return r.get("available_s", r["t_s"] if "t_s" in r else r["stamp_s"])


# The longest the player goes without taking what its subscriptions received, when it is behind
# schedule: 20 ms is 20 samples of a 1 kHz output, far inside the collectors' depth.
DRAIN_EVERY_S = 0.02


def play_records(node, pubs: dict, records, rate_factor: float, edit=None, t_from: float = -1.0, t_to: float = 1e18,
                 kinds=None, sent: Optional[dict] = None, build=None, before_publish=None, after_publish=None) -> dict:
    """The one player: publish the records of `kinds` (default: every kind in `pubs`) whose log
    time is in [t_from, t_to) at `rate_factor` × real time, scheduled on the log's availability
    time (GNSS at its latency). `edit(r)` returns what to publish instead: a list of
    (publisher key, record dict or message); [] drops the record. `build(r)` turns a record dict
    into its message; `before_publish(kind, t)` / `after_publish(kind, t)` are called around each
    record's publishing. Returns the counts sent per publisher key."""
    kinds = set(pubs) if kinds is None else set(kinds)
    sent = {} if sent is None else sent
    start = time.monotonic()
    drained = start
    t_first = None
    for r in records:
        k = r["kind"]
        if k not in kinds:
            continue
        t = r["t_s"] if "t_s" in r else r["stamp_s"]
        if t < t_from or t >= t_to:
            continue
        t_avail = available_s(r)
        if t_first is None:
            t_first = t_avail
        due = start + (t_avail - t_first) / rate_factor
        while True:
            now = time.monotonic()
            if now >= due:
                break
            navros.spin_once(node, timeout_sec=min(due - now, 0.005))
            drained = time.monotonic()
        if now - drained > DRAIN_EVERY_S:
            # behind schedule (a slow or busy machine): still take what arrived, or the node's
            # outputs overflow this process's keep-last readers while it catches up
            navros.spin_once(node, timeout_sec=0.0)
            drained = time.monotonic()
        items = edit(r) if edit is not None else [(k, r)]
        if before_publish is not None:
            before_publish(k, t)
        for pk, m in items:
            if isinstance(m, dict):
                m = build(m)
            pubs[pk].publish(m)
            sent[pk] = sent.get(pk, 0) + 1
        if after_publish is not None:
            after_publish(k, t)
    navros.spin_once(node, timeout_sec=0.0)
    return sent


class Staged:
    """Launches started one after another, used as one: merged return codes, stopped in reverse."""

    def __init__(self, handles):
        self.handles = handles

    @property
    def returncodes(self) -> Dict[str, Optional[int]]:
        out: Dict[str, Optional[int]] = {}
        for h in self.handles:
            out.update(h.returncodes)
        return out

    def stop(self) -> int:
        return max(h.stop() for h in reversed(self.handles))

    def running(self) -> bool:
        return any(h.running() for h in self.handles)


def launch_staged(desc: dict, judge, subs, out=None, shutdown_timeout: float = 3.0, timeout_s: float = 20.0) -> Staged:
    """The description's first entry (the node) first; the rest (the simulator) once each of the
    judge's `subs` has matched a publisher. Why: every topic is volatile and the simulator starts
    when the node's INS subscription matches, while a Fast DDS judge can match the node's outputs
    seconds later and miss the start."""
    from navros.launch import launch
    entries = desc["launch"]
    first = launch({"launch": entries[:1]}, shutdown_timeout=shutdown_timeout, out=out)
    if not publishers_matched(judge, subs, timeout_s):
        first.stop()
        raise AssertionError(f"the judge's subscriptions matched no publisher of the node in {timeout_s} s: "
                             f"{[s.get_publisher_count() for s in subs]}")
    return Staged([first, launch({"launch": entries[1:]}, shutdown_timeout=shutdown_timeout, out=out)])
