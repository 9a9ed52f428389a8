"""A Cyclone DDS peer for the interop suite ONLY (tests/python/test_cyclone_interop.py).

Why it exists: rmw_cyclonedds_cpp is the second DDS vendor a ROS 2 Jazzy user may run, and PyPI
has no rmw_cyclonedds wheel, so the interop suite speaks plain Cyclone DDS (PyPI `cyclonedds`,
the DDS under rmw_cyclonedds_cpp) with the ROS 2 wire conventions: topic `rt/<name>`, type
`<pkg>::msg::dds_::<Type>_`, unkeyed, XCDR1; services in rmw_cyclonedds_cpp's request/reply
mapping. The message classes are built at run time from msg/*.msg plus embedded standard
definitions (navros.cyclone.msgs, .stdmsgs) — a stand-in for rosidl that nothing else uses: the
rest of the harness, the CLI and every other test run on real rclpy (navros).

    from navros import cyclone
    ctx = cyclone.init()                     # loopback-pinned DomainParticipant (netconfig)
    node = cyclone.create_node(ctx, "peer")  # create_publisher / create_subscription(qos_depth=…)
    cyclone.spin_until(node, pred, 5.0)
    ctx.shutdown()
"""

from typing import Optional

from .. import spin_until  # noqa: F401  (the one loop: it takes any node with _spin_once)
from .facade import Context, Node, qos  # noqa: F401
from .msgs import get_message, get_service  # noqa: F401


def init(domain_id: Optional[int] = None) -> Context:
    return Context(None, domain_id)


def create_node(ctx: Context, name: str, namespace: str = "") -> Node:
    return Node(ctx, name, namespace)


