"""navros: a small rclpy-shaped layer over real ROS 2 Jazzy rclpy for talking to the nav_correction
nodes: the test harness, `scripts/navros_cli` and the demos use it.

Why a layer at all: it sets the loopback-only network defaults before rclpy.init (navros._rclpy:
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, FASTDDS_BUILTIN_TRANSPORTS=UDPv4, synchronous publishing,
a 50 ms writer heartbeat), gives publishers and subscriptions the QoS the Rust nodes use
(reliable, volatile, keep-last(depth)) from a depth, and spins by draining every subscription
(rclpy's executor takes one sample per subscription per wait, too slow at kHz topics).

Real rclpy only (the venv of scripts/jazzy_env.sh, or a sourced Jazzy). The Cyclone DDS peer of
the interop suite is a separate module, navros.cyclone, that nothing here imports.
`backend_name()` is 'rclpy' (see there for the legacy NAVROS_BACKEND=cyclonedds of two demo scripts).

    import navros
    navros.init()
    node = navros.create_node("probe")
    Ins = navros.get_message("nav_correction_msgs/msg/InsSolution")
    pub = node.create_publisher(Ins, "/ins/solution", qos_depth=10)
    sub = node.create_subscription(Ins, "/ins/solution", got.append)
    navros.spin_until(node, lambda: got, timeout_sec=5)
    navros.shutdown()
"""

import os
import time
from typing import Callable, Optional

__all__ = ["init", "shutdown", "ok", "create_node", "spin_once", "spin", "spin_until",
           "get_message", "backend_name", "reset_backend"]

_context = None


def backend_name() -> str:
    """'rclpy'. Legacy: an explicit NAVROS_BACKEND=cyclonedds gives 'cyclonedds' (the interop
    peer navros.cyclone behind this API) for scripts/demo_monitor.py and scripts/bench_ros.py
    until they move to rclpy; nothing in the tests or the CLI sets it."""
    want = os.environ.get("NAVROS_BACKEND", "").strip().lower()
    if want not in ("", "rclpy", "cyclonedds"):
        raise ValueError(f"NAVROS_BACKEND={want!r}: want 'rclpy' (or legacy 'cyclonedds')")
    return want or "rclpy"


def reset_backend() -> None:
    """Kept for old callers (the choice is read from NAVROS_BACKEND at each use)."""
    if _context is not None:
        raise RuntimeError("navros.reset_backend() while a context is up: call navros.shutdown() first")


def _impl():
    if backend_name() == "cyclonedds":
        from .cyclone import facade as impl
    else:
        from . import _rclpy as impl
    return impl


def get_message(identifier: str):
    """Message class for 'pkg/msg/Type' (also 'pkg/Type')."""
    if backend_name() == "cyclonedds":
        from .cyclone.msgs import get_message as gm
        return gm(identifier)
    return _impl().get_message(identifier)


def init(args=None, domain_id: Optional[int] = None) -> None:
    """Create the process context. domain_id: argument, else env ROS_DOMAIN_ID, else 0."""
    global _context
    if _context is not None:
        raise RuntimeError("navros.init() called twice without shutdown()")
    _context = _impl().Context(args, domain_id)


def ok() -> bool:
    return _context is not None and bool(_context.ok)


def shutdown() -> None:
    global _context
    if _context is not None:
        ctx, _context = _context, None
        ctx.shutdown()


def _ctx():
    if _context is None:
        raise RuntimeError("call navros.init() first")
    return _context


def create_node(name: str, namespace: str = ""):
    ctx = _ctx()
    if backend_name() == "cyclonedds":
        return _impl().Node(ctx, name, namespace)
    node = _impl().Node(name, namespace)
    ctx.nodes.append(node)
    return node


def spin_once(node, timeout_sec: Optional[float] = None) -> None:
    """Wait up to timeout_sec for work and run what is ready (every sample each subscription holds)."""
    node._spin_once(timeout_sec)


def spin(node) -> None:
    while ok():
        node._spin_once(0.1)


def spin_until(node, predicate: Callable[[], bool], timeout_sec: float) -> bool:
    """Spin until predicate() is true (returns True) or timeout_sec passes (returns False)."""
    deadline = time.monotonic() + timeout_sec
    while True:
        if predicate():
            return True
        left = deadline - time.monotonic()
        if left <= 0:
            return bool(predicate())
        node._spin_once(min(left, 0.05))
