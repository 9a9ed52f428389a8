"""Real-rclpy backend: the same harness API over ROS 2 Jazzy's rclpy (Fast DDS from the PyPI
wheels, or a sourced install).

Why: the pytest suites use only navros, so with real rclpy they run unchanged against a real rmw.
QoS is set explicitly to the profile the Rust nodes use (reliable, volatile, keep-last(depth)).

Network: unless the user chose otherwise, before rclpy.init
- ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, so the rmw discovers and talks on this host only;
- FASTDDS_BUILTIN_TRANSPORTS=UDPv4: Fast DDS's default adds a shared-memory transport whose
  segments (/dev/shm) and port locks are shared by every process on the host whatever its network
  namespace, so two "hermetic" tests could reach each other through them; UDP on `lo` stays
  inside the namespace. Measured: rmw_fastrtps honours this only outside LOCALHOST; under
  LOCALHOST it adds the shared-memory transport itself (/dev/shm/fastrtps_port7411 … appear with
  UDPv4 set), so navros.hermetic gives each isolated process a private /dev/shm as well.

Message classes come from the generated Python packages (`pkg.msg`), found with importlib: the
PyPI wheels have no rosidl_runtime_py.
"""

import importlib
import os
import sys
import time

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def qos(depth: int) -> QoSProfile:
    return QoSProfile(depth=int(depth), reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)


def get_message(identifier: str):
    """Class of 'pkg/msg/Type' (also 'pkg/Type'); LookupError when there is none."""
    parts = identifier.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise LookupError(f"not a message type name: {identifier!r} (want 'pkg/msg/Type')")
    pkg, kind, name = parts
    try:
        mod = importlib.import_module(f"{pkg}.{kind}")
    except ImportError as e:
        raise LookupError(f"no message package {pkg}.{kind} for {identifier!r}: {e}") from e
    try:
        return getattr(mod, name)
    except AttributeError:
        raise LookupError(f"no message type {name} in {pkg}.{kind} ({identifier!r})") from None


_TAKE_BATCH = 256
EXECUTOR_PERIOD_S = 0.1
SHORT_WAIT_S = 0.002    # below this a turn sleeps instead of an rcl wait (which costs ~130 µs on Fast DDS)


class Node:
    """Wraps rclpy.node.Node; only create_publisher/create_subscription change (depth -> QoS).
    Publishers and subscriptions are rclpy's own (get_subscription_count / get_publisher_count).

    Spinning: every subscription's queue is drained on each turn, as the Cyclone backend takes
    every ready sample (rclpy's executor runs one callback per subscription per wait, which at kHz
    topics next to a publishing loop lets the reader's keep-last history overrun: measured 3990
    of 4000 /nav/corrected at 400 Hz with rclpy.spin_once). The wait itself is on a wait set of
    the subscriptions alone: an executor turn rebuilds a wait set of every entity of the node
    (its parameter services, the QoS event handlers of each endpoint) and costs ~290 µs even
    with nothing to do (Cyclone: 5 µs), which a player loop pays thousands of times a second;
    an rcl wait on the subscriptions alone still costs ~130 µs, so a turn shorter than
    SHORT_WAIT_S sleeps instead and then drains (taking from an empty reader: ~2 µs).
    The node's own executor (not the global one, which rclpy.spin_once(node) adds the node to
    and removes it from on every call) still runs on every turn while the node has timers or
    service clients (their callbacks and responses come through it), and otherwise at least
    every EXECUTOR_PERIOD_S, so the node's own services answer."""

    def __init__(self, name: str, namespace: str = ""):
        from rclpy.executors import SingleThreadedExecutor
        self._node = rclpy.create_node(name, namespace=namespace or None)
        self._executor = SingleThreadedExecutor(context=self._node.context)
        self._executor.add_node(self._node)
        self._subs = []
        self._wait_set = None       # (subscription count, rclpy WaitSet) of the fast path
        self._executor_due = 0.0

    def create_publisher(self, msg_type, topic, qos_depth=10):
        if isinstance(msg_type, str):
            msg_type = get_message(msg_type)
        return self._node.create_publisher(msg_type, topic, qos(qos_depth))

    def create_subscription(self, msg_type, topic, callback, qos_depth=10):
        if isinstance(msg_type, str):
            msg_type = get_message(msg_type)
        sub = self._node.create_subscription(msg_type, topic, callback, qos(qos_depth))
        self._subs.append(sub)
        return sub

    def destroy_subscription(self, sub):
        if sub in self._subs:
            self._subs.remove(sub)
        self._wait_set = None
        return self._node.destroy_subscription(sub)

    def _drain(self) -> int:
        n = 0
        for sub in list(self._subs):
            for _ in range(_TAKE_BATCH):
                with sub.handle:
                    got = sub.handle.take_message(sub.msg_type, sub.raw)
                if got is None:
                    break
                sub.callback(got[0])
                n += 1
        return n

    def _wait_subscriptions(self, timeout_sec: float) -> None:
        """Block until a subscription has data or timeout_sec passes (rcl wait set of the
        subscriptions only)."""
        from contextlib import ExitStack
        from rclpy.impl.implementation_singleton import rclpy_implementation as _impl
        subs = self._subs
        with ExitStack() as held:
            for sub in subs:
                held.enter_context(sub.handle)
            held.enter_context(self._node.context.handle)
            if self._wait_set is None or self._wait_set[0] != len(subs):
                self._wait_set = (len(subs), _impl.WaitSet(len(subs), 0, 0, 0, 0, 0, self._node.context.handle))
            ws = self._wait_set[1]
            ws.clear_entities()
            for sub in subs:
                ws.add_subscription(sub.handle)
            ws.wait(int(timeout_sec * 1e9))

    def _spin_once(self, timeout_sec):
        n = self._drain()
        now = time.monotonic()
        if (timeout_sec is None or now >= self._executor_due or not self._subs or any(True for _ in self._node.timers)
                or any(True for _ in self._node.clients)):
            self._executor_due = now + EXECUTOR_PERIOD_S
            self._executor.spin_once(timeout_sec=0.0 if n else timeout_sec)
        elif not n and timeout_sec >= SHORT_WAIT_S:
            self._wait_subscriptions(timeout_sec)
        elif not n and timeout_sec > 0:
            time.sleep(timeout_sec)     # shorter than an rcl wait is worth: what comes meanwhile waits in the reader
        return n + self._drain()

    def destroy_node(self):
        self._subs.clear()
        self._wait_set = None
        try:
            self._executor.remove_node(self._node)
            self._executor.shutdown(timeout_sec=0)
        except Exception:
            pass
        return self._node.destroy_node()

    def __getattr__(self, item):
        return getattr(self._node, item)


def network_defaults(env=None) -> None:
    """Loopback-only defaults for the rmw (see the module doc); what the user set stays."""
    env = os.environ if env is None else env
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")
    # publish() sends in the caller's thread, so samples leave in publishing order across topics
    # (ASYNCHRONOUS hands each writer's data to a sender thread of its own: INS overtook the
    # precession angles published before it, by up to 7 samples, and the node's output drifted
    # from the replay's in test_compensation[rclpy])
    env.setdefault("RMW_FASTRTPS_PUBLICATION_MODE", "SYNCHRONOUS")
    # writers repair a lost sample within 50 ms, not Fast DDS's 3 s heartbeat (see the file)
    env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", os.path.join(os.path.dirname(os.path.abspath(__file__)), "fastdds_profiles.xml"))


def _fastdds_log_level() -> None:
    """NAVROS_FASTDDS_LOG=warning|info: let Fast DDS print its own warnings (its default is errors
    only), the evidence a discovery or matching failure leaves on this side."""
    level = {"error": 0, "warning": 1, "info": 2}.get(os.environ.get("NAVROS_FASTDDS_LOG", "").lower())
    if level is None:
        return
    import ctypes
    import glob
    for path in sorted(glob.glob(os.path.join(sys.prefix, "lib", "libfastrtps.so.*")))[:1]:
        getattr(ctypes.CDLL(path), "_ZN8eprosima7fastdds3dds3Log12SetVerbosityENS2_4KindE")(level)


class Context:
    def __init__(self, args, domain_id):
        network_defaults()
        _fastdds_log_level()
        kw = {}
        if domain_id is not None:
            kw["domain_id"] = int(domain_id)
        elif os.environ.get("ROS_DOMAIN_ID"):
            kw["domain_id"] = int(os.environ["ROS_DOMAIN_ID"])
        rclpy.init(args=args, **kw)
        self.nodes = []

    @property
    def ok(self):
        return rclpy.ok()

    def shutdown(self):
        for n in list(self.nodes):
            try:
                n.destroy_node()
            except Exception:
                pass
        rclpy.try_shutdown()
