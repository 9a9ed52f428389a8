#!/usr/bin/env python3
"""A rosbag2 recorder on real rclpy, as `ros2 bag record -s mcap` does it, written with rosbags
(issue 22: "recorded with a real recorder, written with rosbags").

    scripts/bag_record.py -o BAG [--topics T ...] [--depth 10000] [--wait-for T ...] [--ready-file F] [--counts-file F]
                          [--duration S]

Records the given topics (default: the node's five inputs, its outputs /nav/corrected,
/nav/odometry, /nav/error_estimate, /diagnostics, /nav/fix, /tf, and /sim/truth, /clock) into the rosbag2 bag
directory BAG (metadata.yaml version 9 + one .mcap), until SIGINT/SIGTERM or --duration.

- Lossless as far as a subscriber can be: every subscription is reliable, volatile, keep_last
  `--depth` (10000) samples, and is drained by a loop of its own (every sample each reader holds,
  not rclpy's one callback per subscription per wait).
- Raw: the subscriptions are `raw=True`, so what is written is the CDR exactly as it arrived.
- log_time (the bag's timestamp) is the receive time on the recorder's clock, in ns: system time
  at start plus the monotonic time since (so it never steps), less the sample's age at take (the
  rmw's reception timestamp against the system clock), so the order across topics is the order
  of arrival, not that of the drain loop; within a topic it is never earlier than the sample
  before (a sample repaired after a lost datagram holds back the ones after it, so they arrive
  with it, as a reader delivers them). Messages are written in log_time order (ties: take order).
- Each topic's connection carries the `offered_qos_profiles` of its publishers (as the graph
  shows them when the first message came) and the message definition + RIHS01 hash from a
  rosbags typestore: the Jazzy standard types plus nav_correction_msgs from msg/*.msg.
- A topic not in the known table gets its type from the ROS graph once a publisher shows up.

Network: loopback only (navros's defaults: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, UDPv4), as
every peer of this project.

As a module: `typestore()`, `qos_of()` / `rosbags_qos()`, `Recorder` (takes an rclpy node).
"""

from __future__ import annotations

import argparse
import glob
import heapq
import importlib
import json
import os
import signal
import sys
import time
from typing import Dict, List, Optional

HERE = os.path.dirname(os.path.realpath(__file__))
ROOT = os.path.dirname(HERE)
MSG_DIR = os.path.join(ROOT, "msg")
CUSTOM_PACKAGE = "nav_correction_msgs"

# the node's inputs and outputs, and what platform_sim adds (docs/ros.md "Topics")
INPUT_TOPICS = {
    "/ins/solution": "nav_correction_msgs/msg/InsSolution",
    "/gnss/velocity": "geometry_msgs/msg/TwistWithCovarianceStamped",
    "/doppler/velocity": "nav_correction_msgs/msg/DopplerVelocity",
    "/gyro/precession_angles": "nav_correction_msgs/msg/PrecessionAngles",
    "/gnss/fix": "sensor_msgs/msg/NavSatFix",
}
OUTPUT_TOPICS = {
    "/nav/corrected": "nav_correction_msgs/msg/CorrectedNavigation",
    "/nav/odometry": "nav_msgs/msg/Odometry",
    "/nav/error_estimate": "nav_correction_msgs/msg/ErrorEstimate",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/nav/fix": "sensor_msgs/msg/NavSatFix",
    "/tf": "tf2_msgs/msg/TFMessage",
}
SIM_TOPICS = {
    "/sim/truth": "nav_correction_msgs/msg/SimTruth",
    "/clock": "rosgraph_msgs/msg/Clock",
}
KNOWN_TYPES = {**INPUT_TOPICS, **OUTPUT_TOPICS, **SIM_TOPICS, "/rosout": "rcl_interfaces/msg/Log"}
DEFAULT_TOPICS = [*INPUT_TOPICS, *OUTPUT_TOPICS, *SIM_TOPICS]

DEFAULT_DEPTH = 10000
# a message is written once it is this much older than the newest take (the drain loop takes
# topic after topic, so a later take can carry an earlier arrival; this puts them back in order)
REORDER_HOLD_NS = 200_000_000
IDLE_SLEEP_S = 0.0005


# ------------------------------------------------------------------------------------------------
# types and QoS (no DDS needed: check_replay.py and the unit tests use these)

def typestore(msg_dir: str = MSG_DIR):
    """A rosbags typestore: ROS 2 Jazzy's standard types plus nav_correction_msgs/msg/* from
    `msg_dir`'s .msg files."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted(glob.glob(os.path.join(msg_dir, "*.msg"))):
        name = os.path.splitext(os.path.basename(path))[0]
        with open(path, encoding="utf-8") as f:
            types.update(get_types_from_msg(f.read(), f"{CUSTOM_PACKAGE}/msg/{name}"))
    ts.register(types)
    return ts


def rosbags_qos(history: int, depth: int, reliability: int, durability: int, deadline_ns: int = 0, lifespan_ns: int = 0,
                liveliness: int = 1, lease_ns: int = 0, avoid_ros_namespace_conventions: bool = False):
    """A rosbags Qos from rmw enum values (the same numbering in rclpy and rosbags) and ns durations."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    def t(ns):
        ns = int(ns)
        return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)
    return Qos(QosHistory(int(history)), int(depth), QosReliability(int(reliability)), QosDurability(int(durability)),
               t(deadline_ns), t(lifespan_ns), QosLiveliness(int(liveliness)), t(lease_ns), bool(avoid_ros_namespace_conventions))


def qos_of(profile):
    """The rosbags Qos of an rclpy QoSProfile (a publisher's, as the graph reports it)."""
    return rosbags_qos(int(profile.history), profile.depth, int(profile.reliability), int(profile.durability),
                       profile.deadline.nanoseconds, profile.lifespan.nanoseconds, int(profile.liveliness),
                       profile.liveliness_lease_duration.nanoseconds, profile.avoid_ros_namespace_conventions)


def message_class(type_name: str):
    """The rclpy message class of 'pkg/msg/Type'."""
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def subscription_qos(depth: int):
    """What cannot lose a sample a reliable publisher sent: reliable, volatile (as every peer of
    this project), keep_last `depth`."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=int(depth), reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                      history=HistoryPolicy.KEEP_LAST)


class RecorderClock:
    """ns on the recorder's clock: system time at start + monotonic time since."""

    def __init__(self):
        self.sys0 = time.time_ns()
        self.mono0 = time.monotonic_ns()

    def now(self) -> int:
        return self.sys0 + (time.monotonic_ns() - self.mono0)


# ------------------------------------------------------------------------------------------------
class Recorder:
    """Raw, reliable keep_last(depth) subscriptions on `topics` (topic -> type, or None: from the
    graph) of the rclpy `node`, written to the rosbag2 MCAP bag `path` with rosbags. Call
    `poll()` in a loop (or `spin_until`), then `close()`."""

    def __init__(self, node, path: str, topics, depth: int = DEFAULT_DEPTH, ts=None):
        from rosbags.rosbag2 import StoragePlugin, Writer
        self.node = node
        self.depth = int(depth)
        self.ts = ts or typestore()
        self.clock = RecorderClock()
        if isinstance(topics, dict):
            self.wanted = dict(topics)
        else:
            self.wanted = {t: KNOWN_TYPES.get(t) for t in topics}
        self.subs: Dict[str, object] = {}
        self.types: Dict[str, str] = {}
        self.conns: Dict[str, object] = {}
        self.counts: Dict[str, int] = {t: 0 for t in self.wanted}
        self.heap: List[tuple] = []
        self.seq = 0
        self.newest = 0
        self.last_log: Dict[str, int] = {}
        self.writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.closed = False
        self._subscribe_known()

    # -- subscriptions
    def _subscribe(self, topic: str, type_name: str) -> None:
        if type_name not in self.ts.fielddefs:
            raise ValueError(f"{topic}: type {type_name} is in neither ROS 2 Jazzy's standard types nor {MSG_DIR}")
        try:
            cls = message_class(type_name)
        except (ImportError, AttributeError, ValueError):
            raise ValueError(f"{topic}: no Python message class for {type_name} in {sys.executable}'s packages") from None
        self.subs[topic] = self.node.create_subscription(cls, topic, lambda _m: None, subscription_qos(self.depth), raw=True)
        self.types[topic] = type_name

    def _subscribe_known(self) -> None:
        for topic, ty in self.wanted.items():
            if ty is not None and topic not in self.subs:
                self._subscribe(topic, ty)

    def discover(self) -> None:
        """Subscribe the topics of unknown type whose type the graph now shows."""
        missing = [t for t, ty in self.wanted.items() if ty is None and t not in self.subs]
        if not missing:
            return
        graph = dict(self.node.get_topic_names_and_types())
        for t in missing:
            if graph.get(t):
                self.wanted[t] = graph[t][0]
                try:
                    self._subscribe(t, graph[t][0])
                except (ValueError, ImportError, AttributeError) as e:
                    print(f"bag_record.py: not recording {t}: {e}", file=sys.stderr, flush=True)

    def matched(self, topics) -> bool:
        """Every one of `topics` has a subscription that matched a publisher."""
        return all(t in self.subs and self.subs[t].get_publisher_count() > 0 for t in topics)

    # -- recording
    def _connection(self, topic: str):
        c = self.conns.get(topic)
        if c is None:
            offered = [qos_of(i.qos_profile) for i in self.node.get_publishers_info_by_topic(topic)]
            c = self.writer.add_connection(topic, self.types[topic], typestore=self.ts, offered_qos_profiles=offered)
            self.conns[topic] = c
        return c

    def drain(self) -> int:
        """Take every sample every reader holds; returns how many."""
        n = 0
        for topic, sub in self.subs.items():
            while True:
                with sub.handle:
                    got = sub.handle.take_message(sub.msg_type, True)
                if got is None:
                    break
                data, info = got
                take = self.clock.now()
                age = time.time_ns() - int(info.get("received_timestamp", 0) or 0) if isinstance(info, dict) else -1
                log_time = take - age if 0 <= age < 10_000_000_000 else take
                # a reader delivers one writer's samples in order; a repaired sample (its first
                # datagram lost) has a later reception stamp than the ones after it, and they
                # were not available before it: never earlier than the topic's previous sample
                log_time = max(log_time, self.last_log.get(topic, 0))
                self.last_log[topic] = log_time
                self.seq += 1
                heapq.heappush(self.heap, (log_time, self.seq, topic, bytes(data)))
                self.counts[topic] = self.counts.get(topic, 0) + 1
                self.newest = max(self.newest, take)
                n += 1
        self._write(self.newest - REORDER_HOLD_NS)
        return n

    def _write(self, upto: int) -> None:
        while self.heap and self.heap[0][0] <= upto:
            log_time, _, topic, data = heapq.heappop(self.heap)
            self.writer.write(self._connection(topic), log_time, data)

    def poll(self, timeout_s: float = IDLE_SLEEP_S) -> int:
        """One turn: subscribe newly discovered topics, drain; sleep `timeout_s` if nothing came."""
        self.discover()
        n = self.drain()
        if n == 0 and timeout_s > 0:
            time.sleep(timeout_s)
        return n

    def spin_until(self, predicate, timeout_s: float) -> bool:
        end = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() >= end:
                return bool(predicate())
            self.poll()
        return True

    def close(self) -> Dict[str, int]:
        """Take what is left, write everything, close the bag; returns the counts per topic. A
        topic that got no message still gets its connection (as `ros2 bag record` lists it)."""
        if self.closed:
            return dict(self.counts)
        self.drain()
        self._write(1 << 63)
        for topic in self.subs:
            self._connection(topic)
        self.writer.close()
        self.closed = True
        return dict(self.counts)


# ------------------------------------------------------------------------------------------------
def _parse(argv):
    p = argparse.ArgumentParser(prog="bag_record.py", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-o", "--output", required=True, help="bag directory to create (must not exist)")
    p.add_argument("--topics", nargs="+", default=None, help=f"topics to record (default: {' '.join(DEFAULT_TOPICS)})")
    p.add_argument("--depth", type=int, default=DEFAULT_DEPTH, help="keep-last depth of every subscription (default %(default)s)")
    p.add_argument("--wait-for", nargs="+", default=[], metavar="TOPIC",
                   help="say ready (stderr, and --ready-file) once these topics' subscriptions have matched a publisher")
    p.add_argument("--ready-file", default=None, help="file to create when --wait-for is met (at once without --wait-for)")
    p.add_argument("--counts-file", default=None,
                   help="keep the messages received per topic in this JSON file (rewritten whole as they come), "
                        "so a caller can wait for what it expects instead of sleeping")
    p.add_argument("--duration", type=float, default=None, help="stop after this many seconds (default: at SIGINT/SIGTERM)")
    p.add_argument("--node-name", default="bag_record")
    a = p.parse_args(argv)
    if a.depth < 1:
        p.error("--depth must be >= 1")
    return a


def main(argv=None) -> int:
    a = _parse(sys.argv[1:] if argv is None else argv)
    if os.path.exists(a.output):
        print(f"bag_record.py: {a.output} exists; give a new bag directory", file=sys.stderr)
        return 2
    try:
        import rclpy
        import rosbags  # noqa: F401
    except ImportError as e:
        print(f"bag_record.py: {sys.executable} lacks {e.name}: run it with the ROS 2 Jazzy venv's python "
              f"(scripts/jazzy_env.sh builds it)", file=sys.stderr)
        return 2
    sys.path.insert(0, HERE)
    from navros._rclpy import network_defaults
    network_defaults()      # loopback only, as every peer here
    topics = a.topics or DEFAULT_TOPICS
    stop = {"now": False}

    def on_signal(_s, _f):
        stop["now"] = True
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    dom = os.environ.get("ROS_DOMAIN_ID")
    rclpy.init(args=None, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO, **({"domain_id": int(dom)} if dom else {}))
    node = rclpy.create_node(a.node_name)
    try:
        rec = Recorder(node, a.output, topics, depth=a.depth)
    except (ValueError, OSError, ImportError) as e:
        print(f"bag_record.py: {e}", file=sys.stderr)
        node.destroy_node()
        rclpy.try_shutdown()
        return 2
    print(f"bag_record.py: recording {', '.join(topics)} into {a.output}", file=sys.stderr, flush=True)
    ready = not a.wait_for
    if ready and a.ready_file:
        open(a.ready_file, "w").close()
    end = time.monotonic() + a.duration if a.duration is not None else None
    written = None
    try:
        while not stop["now"] and (end is None or time.monotonic() < end):
            rec.poll()
            if a.counts_file and rec.counts != written:
                written = dict(rec.counts)
                with open(a.counts_file + ".tmp", "w", encoding="utf-8") as f:
                    json.dump(written, f)
                os.replace(a.counts_file + ".tmp", a.counts_file)
            if not ready and rec.matched(a.wait_for):
                ready = True
                print(f"bag_record.py: ready: {', '.join(a.wait_for)} matched", file=sys.stderr, flush=True)
                if a.ready_file:
                    open(a.ready_file, "w").close()
        counts = rec.close()
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print("bag_record.py: done: " + " ".join(f"{t} {n}" for t, n in counts.items()), file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
