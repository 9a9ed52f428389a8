"""The Cyclone DDS peer of the interop suite (navros.cyclone): an rclpy-shaped node on PyPI cyclonedds with ROS 2 wire conventions.

Why these choices (each one measured against ros2-client/RustDDS and rmw_cyclonedds_cpp):
topic `rt/<absolute name>`; type `<pkg>::msg::dds_::<Type>_`, unkeyed; QoS reliable (max blocking
1 s), volatile, keep-last(depth) on writer and reader; data representation pinned to XCDR1 -- a
keyed type or XCDR2 silently fails to match RustDDS. The participant is loopback-pinned through
`netconfig.ensure_loopback_env()` before it is created.

Not provided: ros_discovery_info (so `ros2 node list` on a real ROS 2 host does not show our nodes),
parameters, services, sim time.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from typing import Callable, Dict, List, Optional

from .. import netconfig
from .msgs import get_message, message_type_name

_TAKE_BATCH = 256


class Time:
    """Like rclpy.time.Time: nanoseconds since the epoch of the system clock."""

    def __init__(self, nanoseconds: int = 0):
        self.nanoseconds = int(nanoseconds)

    def to_msg(self):
        t = get_message("builtin_interfaces/msg/Time")()
        t.sec = self.nanoseconds // 1_000_000_000
        t.nanosec = self.nanoseconds % 1_000_000_000
        return t

    def seconds_nanoseconds(self):
        return divmod(self.nanoseconds, 1_000_000_000)

    def __sub__(self, other):
        return self.nanoseconds - other.nanoseconds

    def __repr__(self):
        return f"Time(nanoseconds={self.nanoseconds})"


class Clock:
    def now(self) -> Time:
        return Time(time.time_ns())


class Logger:
    def __init__(self, name: str):
        self.name = name

    def _log(self, level: str, msg: str):
        t = time.time()
        print(f"[{level}] [{t:.9f}] [{self.name}]: {msg}", file=sys.stderr, flush=True)

    def debug(self, msg):
        if os.environ.get("NAVROS_DEBUG"):
            self._log("DEBUG", msg)

    def info(self, msg):
        self._log("INFO", msg)

    def warn(self, msg):
        self._log("WARN", msg)

    warning = warn

    def error(self, msg):
        self._log("ERROR", msg)

    def fatal(self, msg):
        self._log("FATAL", msg)


def resolve_topic(topic: str, namespace: str, node_name: str,
                  remaps: Optional[Dict[str, str]] = None) -> str:
    """ROS 2 name resolution: absolute, relative to the namespace, or '~' (node private)."""
    ns = namespace if namespace.startswith("/") else "/" + namespace
    ns = ns.rstrip("/")
    if topic.startswith("~"):
        name = f"{ns}/{node_name}" + topic[1:]
    elif topic.startswith("/"):
        name = topic
    else:
        name = f"{ns}/{topic}"
    name = "/" + name.strip("/")
    if remaps:
        for src in (name, topic):
            if src in remaps:
                dst = remaps[src]
                return dst if dst.startswith("/") else f"{ns}/{dst}"
    return name


def qos(depth: int):
    from cyclonedds.core import Policy, Qos
    from cyclonedds.util import duration
    return Qos(
        Policy.Reliability.Reliable(max_blocking_time=duration(seconds=1)),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(depth=int(depth)),
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )


class Context:
    """One DomainParticipant per process (as rclpy has one per context)."""

    def __init__(self, args: Optional[List[str]], domain_id: Optional[int]):
        netconfig.ensure_loopback_env()
        from cyclonedds.domain import DomainParticipant
        self.domain_id = netconfig.domain_id(domain_id)
        self.participant = DomainParticipant(self.domain_id)
        self.topics: Dict[str, object] = {}
        self.nodes: List["Node"] = []
        self.remaps, self.node_name, self.node_ns = _parse_ros_args(args or [])
        self.lock = threading.Lock()
        self.ok = True

    def topic(self, name: str, msg_type: type):
        from cyclonedds.topic import Topic
        key = f"rt{name}"
        with self.lock:
            t = self.topics.get(key)
            if t is None:
                t = Topic(self.participant, key, msg_type)
                self.topics[key] = (t, msg_type)
                return t
            t, existing = t
            if existing is not msg_type and message_type_name(existing) != message_type_name(msg_type):
                raise TypeError(f"topic {name} already has type {message_type_name(existing)}")
            return t

    def shutdown(self):
        self.ok = False
        for n in list(self.nodes):
            n.destroy_node()
        self.topics.clear()
        self.participant = None
        import gc
        gc.collect()


def _parse_ros_args(args: List[str]):
    remaps, name, ns = {}, None, None
    if "--ros-args" not in args:
        return remaps, name, ns
    it = iter(args[args.index("--ros-args") + 1:])
    for a in it:
        if a == "--":
            break
        if a in ("-r", "--remap"):
            rule = next(it, "")
            if ":=" in rule:
                k, v = rule.split(":=", 1)
                if k == "__node" or k == "__name":
                    name = v
                elif k == "__ns":
                    ns = v
                else:
                    remaps[k] = v
    return remaps, name, ns


class Publisher:
    def __init__(self, node: "Node", msg_type: type, topic: str, depth: int):
        from cyclonedds.pub import DataWriter
        self.msg_type = msg_type
        self.topic_name = topic
        self._topic = node.context.topic(topic, msg_type)
        self._writer = DataWriter(node.context.participant, self._topic, qos=qos(depth))

    def publish(self, msg):
        if not isinstance(msg, self.msg_type):
            raise TypeError(f"publish on {self.topic_name}: expected {message_type_name(self.msg_type)}, "
                            f"got {type(msg).__name__}")
        self._writer.write(msg)

    def get_subscription_count(self) -> int:
        return len(self._writer.get_matched_subscriptions())

    def wait_for_acknowledgments(self, timeout_sec: float = 1.0) -> bool:
        from cyclonedds.util import duration
        try:
            return bool(self._writer.wait_for_acks(duration(seconds=timeout_sec)))
        except Exception:
            return False

    def destroy(self):
        self._writer = None


class Subscription:
    def __init__(self, node: "Node", msg_type: type, topic: str, callback: Callable, depth: int):
        from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState
        from cyclonedds.sub import DataReader
        self.msg_type = msg_type
        self.topic_name = topic
        self.callback = callback
        self._topic = node.context.topic(topic, msg_type)
        self._reader = DataReader(node.context.participant, self._topic, qos=qos(depth))
        self.condition = ReadCondition(
            self._reader, SampleState.Any | ViewState.Any | InstanceState.Any)

    def take(self) -> list:
        out = []
        while True:
            batch = self._reader.take(N=_TAKE_BATCH)
            out.extend(s for s in batch if isinstance(s, self.msg_type))
            if len(batch) < _TAKE_BATCH:
                return out

    def get_publisher_count(self) -> int:
        return len(self._reader.get_matched_publications())

    def destroy(self):
        self._reader = None


class Timer:
    def __init__(self, period_s: float, callback: Callable):
        if period_s <= 0:
            raise ValueError("timer period must be > 0")
        self.period = float(period_s)
        self.callback = callback
        self.next_due = time.monotonic() + self.period
        self.cancelled = False

    def cancel(self):
        self.cancelled = True

    def reset(self):
        self.cancelled = False
        self.next_due = time.monotonic() + self.period

    def is_canceled(self):
        return self.cancelled


class Node:
    def __init__(self, context: Context, name: str, namespace: str = ""):
        from cyclonedds.core import WaitSet
        self.context = context
        self._name = context.node_name or name
        ns = context.node_ns if context.node_ns is not None else namespace
        self._namespace = "/" + ns.strip("/") if ns.strip("/") else "/"
        self.publishers: List[Publisher] = []
        self.subscriptions: List[Subscription] = []
        self.timers: List[Timer] = []
        self._waitset = WaitSet(context.participant)
        self._logger = Logger(self._name)
        self._clock = Clock()
        context.nodes.append(self)

    # identity -------------------------------------------------------------------------------
    def get_name(self) -> str:
        return self._name

    def get_namespace(self) -> str:
        return self._namespace

    def get_fully_qualified_name(self) -> str:
        return self._namespace.rstrip("/") + "/" + self._name

    def get_clock(self) -> Clock:
        return self._clock

    def get_logger(self) -> Logger:
        return self._logger

    def resolve_topic_name(self, topic: str) -> str:
        return resolve_topic(topic, self._namespace, self._name, self.context.remaps)

    # entities -------------------------------------------------------------------------------
    def create_publisher(self, msg_type, topic: str, qos_depth: int = 10) -> Publisher:
        if isinstance(msg_type, str):
            msg_type = get_message(msg_type)
        p = Publisher(self, msg_type, self.resolve_topic_name(topic), qos_depth)
        self.publishers.append(p)
        return p

    def create_subscription(self, msg_type, topic: str, callback: Callable,
                            qos_depth: int = 10) -> Subscription:
        if isinstance(msg_type, str):
            msg_type = get_message(msg_type)
        s = Subscription(self, msg_type, self.resolve_topic_name(topic), callback, qos_depth)
        self._waitset.attach(s.condition)
        self.subscriptions.append(s)
        return s

    def create_timer(self, period_s: float, callback: Callable) -> Timer:
        t = Timer(period_s, callback)
        self.timers.append(t)
        return t

    def destroy_publisher(self, p: Publisher):
        if p in self.publishers:
            self.publishers.remove(p)
            p.destroy()

    def destroy_subscription(self, s: Subscription):
        if s in self.subscriptions:
            self._waitset.detach(s.condition)
            self.subscriptions.remove(s)
            s.destroy()

    def destroy_timer(self, t: Timer):
        if t in self.timers:
            self.timers.remove(t)

    def count_publishers(self, topic: str) -> int:
        return _count_endpoints(self, topic, publications=True)

    def count_subscribers(self, topic: str) -> int:
        return _count_endpoints(self, topic, publications=False)

    def destroy_node(self):
        for s in list(self.subscriptions):
            self.destroy_subscription(s)
        for p in list(self.publishers):
            self.destroy_publisher(p)
        self.timers.clear()
        if self in self.context.nodes:
            self.context.nodes.remove(self)

    # executor -------------------------------------------------------------------------------
    def _spin_once(self, timeout_sec: Optional[float]) -> int:
        """Wait for data or the next timer (no busy loop), then run every ready callback."""
        now = time.monotonic()
        wait = None if timeout_sec is None or timeout_sec < 0 else float(timeout_sec)
        live = [t for t in self.timers if not t.cancelled]
        if live:
            due = min(t.next_due for t in live) - now
            wait = max(0.0, due) if wait is None else max(0.0, min(wait, due))
        ran = 0
        if self.subscriptions:
            from cyclonedds.util import duration
            if wait is None:
                self._waitset.wait(duration(infinite=True))
            elif wait > 0:
                self._waitset.wait(int(wait * 1e9))
        elif wait is None:
            time.sleep(3600)
        elif wait > 0:
            time.sleep(wait)
        for s in list(self.subscriptions):
            if s.condition.triggered:
                for msg in s.take():
                    s.callback(msg)
                    ran += 1
        now = time.monotonic()
        for t in list(self.timers):
            if not t.cancelled and t.next_due <= now + 1e-4:
                t.next_due += t.period
                if t.next_due < now:  # fell behind: skip missed periods as rclpy does
                    t.next_due = now + t.period
                t.callback()
                ran += 1
        return ran


def _count_endpoints(node: Node, topic: str, publications: bool) -> int:
    from cyclonedds.builtin import (BuiltinDataReader, BuiltinTopicDcpsPublication,
                                    BuiltinTopicDcpsSubscription)
    name = "rt" + node.resolve_topic_name(topic)
    which = BuiltinTopicDcpsPublication if publications else BuiltinTopicDcpsSubscription
    r = BuiltinDataReader(node.context.participant, which)
    return sum(1 for s in r.read(N=1000) if getattr(s, "topic_name", None) == name)
