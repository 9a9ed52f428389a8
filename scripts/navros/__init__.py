"""navros: an rclpy-shaped Python API for talking to the nav_correction nodes over ROS 2 DDS.

Why: tests, demos and users need Python peers for the Rust nodes, with or without ROS 2 installed.
Two backends, chosen at first use: real `rclpy` when it imports and env NAVROS_BACKEND is not
`cyclonedds`; otherwise PyPI `cyclonedds` speaking the exact ROS 2 wire format (see
navros._cyclone). Code written against this module runs unchanged on both. The choice holds for
the process; `reset_backend()` lets a forked child choose again (navros.hermetic.run_in_netns
does that with its `backend` argument).

Network: the Cyclone backend pins DDS to loopback (navros.netconfig) unless
ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET or CYCLONEDDS_URI is set by the user; the rclpy backend sets
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and FASTDDS_BUILTIN_TRANSPORTS=UDPv4 unless set
(navros._rclpy).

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

_backend_name: Optional[str] = None
_context = None


def backend_name() -> str:
    """'rclpy' or 'cyclonedds' (decided once per process, at first use; see reset_backend).

    NAVROS_BACKEND=cyclonedds or rclpy chooses; unset, real rclpy when it imports."""
    global _backend_name
    if _backend_name is None:
        want = os.environ.get("NAVROS_BACKEND", "").strip().lower()
        if want not in ("", "rclpy", "cyclonedds"):
            raise ValueError(f"NAVROS_BACKEND={want!r}: want 'rclpy' or 'cyclonedds'")
        if want != "cyclonedds":
            try:
                import rclpy  # noqa: F401
                _backend_name = "rclpy"
            except ImportError:
                if want == "rclpy":
                    raise
                _backend_name = "cyclonedds"
        else:
            _backend_name = "cyclonedds"
    return _backend_name


def reset_backend() -> None:
    """Forget the backend choice, so the next use decides again from NAVROS_BACKEND (e.g. in a
    forked child that is to speak another backend than its parent). Only between contexts."""
    global _backend_name
    if _context is not None:
        raise RuntimeError("navros.reset_backend() while a context is up: call navros.shutdown() first")
    _backend_name = None


def _impl():
    if backend_name() == "rclpy":
        from . import _rclpy as impl
    else:
        from . import _cyclone as impl
    return impl


def get_message(identifier: str):
    """Message class for 'pkg/msg/Type' (also 'pkg/Type')."""
    if backend_name() == "rclpy":
        return _impl().get_message(identifier)
    from .msgs import get_message as gm
    return gm(identifier)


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
    impl = _impl()
    node = impl.Node(name, namespace) if backend_name() == "rclpy" else impl.Node(ctx, name, namespace)
    if backend_name() == "rclpy":
        ctx.nodes.append(node)
    return node


def spin_once(node, timeout_sec: Optional[float] = None) -> None:
    """Wait up to timeout_sec for work and run what is ready (Cyclone: all ready callbacks)."""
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
