"""Run DDS code in a private network namespace so tests are hermetic and send nothing off-host.

Why: a DDS test must neither see other DDS processes on the machine nor leak packets. A fresh net
namespace (unshare CLONE_NEWNET, needs root or CAP_SYS_ADMIN) holds only `lo`, which we bring up.
If unshare is refused we fall back to loopback only (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST for
Fast DDS, the loopback-pinned Cyclone config of navros.netconfig) with a test-unique ROS_DOMAIN_ID and print a notice -- never to the open network.

Shared memory crosses network namespaces: /dev/shm is the host's. Fast DDS (real rclpy) names its
shared-memory "ports" after the RTPS port (e.g. /dev/shm/fastrtps_port7411), and rmw_fastrtps
adds that transport whenever ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, whatever
FASTDDS_BUILTIN_TRANSPORTS says (measured: the segments appear with it set to UDPv4). Two
namespaces each get participant 0 and would open the same segments. So the isolated process also
gets a mount namespace with a fresh tmpfs on /dev/shm (private_shm); if that is refused, a notice
says so.

Python:  run_in_netns(fn, *args, timeout_s=60, backend=None, **kw) -> fn's return value (must
         pickle); an exception in fn is re-raised in the caller with the child's traceback.
         backend: None (inherit) or 'rclpy' (the default stack) — or 'cyclonedds', for the
         Cyclone interop suite only: the child's navros API then runs on the Cyclone peer
         (navros.cyclone). Either sets RMW_IMPLEMENTATION (rmw_fastrtps_cpp | rmw_cyclonedds_cpp)
         as a user of that RMW has it.
CLI:     python3 -m navros.hermetic -- CMD ARGS...   (runs CMD in a fresh namespace, lo up)

No DDS participant (rclpy context, Cyclone participant) may exist in the calling process before
the fork: a participant's threads and sockets do not survive fork.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import fcntl
import gc
import multiprocessing
import os
import pickle
import socket
import struct
import sys
import traceback
from typing import Any, Callable

CLONE_NEWNET = 0x40000000
CLONE_NEWNS = 0x00020000
_MS_NOSUID, _MS_NODEV, _MS_REC, _MS_PRIVATE = 0x2, 0x4, 0x4000, 0x40000
_SIOCGIFFLAGS = 0x8913
_SIOCSIFFLAGS = 0x8914
_IFF_UP = 0x1


class HermeticError(RuntimeError):
    """The function failed in the child; the message carries the child's traceback."""


def _libc():
    return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)


def unshare_net() -> None:
    """Move this process into a new network namespace and bring `lo` up. Raises OSError."""
    if _libc().unshare(CLONE_NEWNET) != 0:
        err = ctypes.get_errno()
        raise OSError(err, f"unshare(CLONE_NEWNET): {os.strerror(err)}")
    _lo_up()


def private_shm() -> None:
    """Give this process (and what it starts) its own /dev/shm: a new mount namespace whose mounts
    do not propagate back, with a fresh tmpfs on /dev/shm. Raises OSError."""
    libc = _libc()
    libc.mount.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_char_p, ctypes.c_ulong, ctypes.c_char_p]

    def check(rc, what):
        if rc != 0:
            err = ctypes.get_errno()
            raise OSError(err, f"{what}: {os.strerror(err)}")

    check(libc.unshare(CLONE_NEWNS), "unshare(CLONE_NEWNS)")
    check(libc.mount(b"none", b"/", None, _MS_REC | _MS_PRIVATE, None), "mount --make-rprivate /")
    check(libc.mount(b"tmpfs", b"/dev/shm", b"tmpfs", _MS_NOSUID | _MS_NODEV, b"mode=1777"), "mount tmpfs /dev/shm")


def _lo_up() -> None:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        ifr = struct.pack("16sh14x", b"lo", 0)
        flags = struct.unpack("16sh14x", fcntl.ioctl(s, _SIOCGIFFLAGS, ifr))[1]
        fcntl.ioctl(s, _SIOCSIFFLAGS, struct.pack("16sh14x", b"lo", flags | _IFF_UP))
    finally:
        s.close()


def isolate(notice_stream=None) -> str:
    """Isolate the current process: net namespace if allowed, else loopback pin + unique domain.

    Returns 'netns' or 'loopback'. Must run before any Cyclone participant is created.
    """
    from . import netconfig
    try:
        private_shm()
    except OSError as e:
        print(f"navros.hermetic: NOTICE: no private /dev/shm ({e}); shared-memory DDS transports "
              f"(Fast DDS under real rclpy) may reach other namespaces' processes",
              file=notice_stream or sys.stderr, flush=True)
    try:
        unshare_net()
        return "netns"
    except OSError as e:
        dom = 100 + os.getpid() % 100
        os.environ["ROS_DOMAIN_ID"] = str(dom)
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        os.environ["CYCLONEDDS_URI"] = netconfig.LOOPBACK_XML  # whatever was set: loopback only
        print(f"navros.hermetic: NOTICE: no private network namespace ({e}); running "
              f"loopback-pinned on ROS_DOMAIN_ID={dom} instead (not hermetic against other "
              f"DDS processes on this host on that domain)",
              file=notice_stream or sys.stderr, flush=True)
        return "loopback"


# The RMW of each DDS stack a test speaks (rclpy's PyPI wheels have Fast DDS only; the interop
# suite's Cyclone peer is what rmw_cyclonedds_cpp runs on), exported to the child's environment as
# a user of that RMW has it (the node serves both request/reply mappings whatever it says).
RMW_OF_BACKEND = {"cyclonedds": "rmw_cyclonedds_cpp", "rclpy": "rmw_fastrtps_cpp"}


def _use_backend(backend) -> None:
    """In the child: RMW_IMPLEMENTATION of that stack (before any DDS use); 'cyclonedds' also puts
    navros's API on the interop peer (navros.cyclone, NAVROS_BACKEND=cyclonedds) — for
    tests/python/test_cyclone_interop.py only."""
    if backend is None:
        return
    if backend not in RMW_OF_BACKEND:
        raise ValueError(f"backend {backend!r}: want one of {sorted(RMW_OF_BACKEND)} or None")
    os.environ["RMW_IMPLEMENTATION"] = RMW_OF_BACKEND[backend]
    if backend == "cyclonedds":
        os.environ["NAVROS_BACKEND"] = "cyclonedds"
    else:
        os.environ.pop("NAVROS_BACKEND", None)


def _start_capture(fn):
    """With NAVROS_CAPTURE_DIR set: tcpdump on this namespace's `lo` into
    <dir>/<test>-<pid>.pcap (whole datagrams; decode with `tshark -r F -Y rtps`), for the
    silent-reader hunt (docs/ros.md). None otherwise, or when tcpdump is missing."""
    d = os.environ.get("NAVROS_CAPTURE_DIR")
    if not d:
        return None
    import re
    import shutil
    import subprocess
    import time
    if not shutil.which("tcpdump"):
        print("navros.hermetic: NAVROS_CAPTURE_DIR set but no tcpdump", file=sys.stderr)
        return None
    os.makedirs(d, exist_ok=True)
    test = os.environ.get("PYTEST_CURRENT_TEST", getattr(fn, "__name__", "run")).split(" ")[0]
    path = os.path.join(d, f"{re.sub(r'[^A-Za-z0-9_.-]+', '_', test)}-{os.getpid()}.pcap")
    p = subprocess.Popen(["tcpdump", "-i", "lo", "-U", "-s", "0", "-w", path, "udp"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    end = time.monotonic() + 3
    while not os.path.exists(path) and time.monotonic() < end:
        time.sleep(0.02)
    return p


def _stop_capture(p) -> None:
    if p is None:
        return
    p.terminate()
    try:
        p.wait(5)
    except Exception:
        p.kill()


def _child(conn, fn, args, kw, backend=None):
    try:
        # The child inherits the whole pytest heap (cached flights, earlier tests' records). Left
        # to the collector, every full collection walks it while the DDS peers must keep up with
        # kHz topics: seconds-long pauses, reliable-QoS history overrun, lost samples (seen as
        # 2–17 % of /nav/odometry lost late in the suite, never alone). Freeze what was inherited
        # so the collector only sees what the child allocates.
        gc.collect()
        gc.freeze()
        isolate()
        _use_backend(backend)
        capture = _start_capture(fn)
        try:
            result = fn(*args, **kw)
        finally:
            _stop_capture(capture)
        try:
            payload = pickle.dumps(("ok", result))
        except Exception as e:  # unpicklable return value
            payload = pickle.dumps(("err", f"return value of {fn!r} does not pickle: {e!r}"))
    except BaseException:
        payload = pickle.dumps(("err", traceback.format_exc()))
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except Exception:
        pass
    conn.send_bytes(payload)
    conn.close()


def run_in_netns(fn: Callable[..., Any], *args, timeout_s: float = 60.0, backend: str = None, **kw) -> Any:
    """Run fn(*args, **kw) in a forked child inside a fresh network namespace; return its value.
    backend: the child's RMW_IMPLEMENTATION ('cyclonedds' | 'rclpy'; None: as this process)."""
    if backend is not None and backend not in RMW_OF_BACKEND:
        raise ValueError(f"backend {backend!r}: want one of {sorted(RMW_OF_BACKEND)} or None")
    ctx = multiprocessing.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(child, fn, args, kw, backend), daemon=True)
    proc.start()
    child.close()
    try:
        if not parent.poll(timeout_s):
            raise TimeoutError(f"{getattr(fn, '__name__', fn)} did not finish within {timeout_s} s")
        try:
            status, value = pickle.loads(parent.recv_bytes())
        except EOFError:
            proc.join(5)
            raise HermeticError(f"child died without a result (exit code {proc.exitcode})")
    finally:
        if proc.is_alive():
            proc.join(5)
        if proc.is_alive():
            proc.kill()
            proc.join(5)
        parent.close()
    if status == "ok":
        return value
    raise HermeticError(f"in network namespace:\n{value}")


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "--":
        argv = argv[1:]
    if not argv:
        print("usage: python3 -m navros.hermetic -- CMD [ARGS...]", file=sys.stderr)
        return 2
    mode = isolate()
    if os.environ.get("NAVROS_DEBUG"):
        print(f"navros.hermetic: isolation={mode}", file=sys.stderr)
    try:
        os.execvp(argv[0], argv)
    except OSError as e:
        print(f"navros.hermetic: cannot run {argv[0]}: {e}", file=sys.stderr)
        return 127


if __name__ == "__main__":
    sys.exit(main())
