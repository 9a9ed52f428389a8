"""Real-rclpy backend: the same harness API over a sourced ROS 2 Jazzy install.

Why: the pytest suites use only navros, so on a machine with ROS 2 they run unchanged against the
real rmw. QoS is set explicitly to the profile the Rust nodes use (reliable, volatile,
keep-last(depth)). Unless the user chose a discovery range, we set ROS_AUTOMATIC_DISCOVERY_RANGE
=LOCALHOST before rclpy.init so the rmw stays on this host as well.
"""

import os

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def qos(depth: int) -> QoSProfile:
    return QoSProfile(depth=int(depth), reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)


def get_message(identifier: str):
    from rosidl_runtime_py.utilities import get_message as _gm
    parts = identifier.split("/")
    if len(parts) == 2:
        identifier = f"{parts[0]}/msg/{parts[1]}"
    return _gm(identifier)


class Node:
    """Wraps rclpy.node.Node; only create_publisher/create_subscription change (depth -> QoS)."""

    def __init__(self, name: str, namespace: str = ""):
        self._node = rclpy.create_node(name, namespace=namespace or None)

    def create_publisher(self, msg_type, topic, qos_depth=10):
        if isinstance(msg_type, str):
            msg_type = get_message(msg_type)
        return self._node.create_publisher(msg_type, topic, qos(qos_depth))

    def create_subscription(self, msg_type, topic, callback, qos_depth=10):
        if isinstance(msg_type, str):
            msg_type = get_message(msg_type)
        return self._node.create_subscription(msg_type, topic, callback, qos(qos_depth))

    def _spin_once(self, timeout_sec):
        rclpy.spin_once(self._node, timeout_sec=timeout_sec)
        return 1

    def __getattr__(self, item):
        return getattr(self._node, item)


class Context:
    def __init__(self, args, domain_id):
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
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
