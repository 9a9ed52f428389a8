"""Tests of the Python harness itself (scripts/navros) on real rclpy: the hermetic runner, the
loopback pin, spinning, an exact round trip through Fast DDS, and that nothing on the rclpy path
imports the Cyclone interop peer. The CLI and launcher are test_cli.py's; the Cyclone peer is
exercised against the node by test_cyclone_interop.py.

Every DDS test runs inside `run_in_netns` (a fresh network namespace with only `lo`), so it is
hermetic; where unshare is refused the harness falls back to loopback with a unique domain and says
so. Run: `python3 -m pytest -q tests/python/test_harness.py` from the repo root.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
import time

import pytest

import navros
from navros import msgutil
from navros.hermetic import HermeticError, run_in_netns
import nodekit as nk

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PY = sys.executable


def _env():
    """Environment of a harness subprocess: navros importable."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.path.join(ROOT, "scripts") + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONUNBUFFERED"] = "1"
    return env


_plain = nk.plain


def test_the_rclpy_path_never_imports_the_cyclone_peer():
    """navros, its params, CLI, launcher and hermetic runner (and the test kits) load without
    cyclonedds or navros.cyclone: the Cyclone stand-in for rosidl is the interop suite's only."""
    code = textwrap.dedent("""\
        import sys
        sys.path[:0] = [sys.argv[1], sys.argv[2]]
        import navros, navros.params, navros.cli, navros.launch, navros.hermetic, navros.msgutil
        import nodekit, faultkit, judges
        bad = sorted(m for m in sys.modules if m.startswith(("cyclonedds", "navros.cyclone")))
        print(navros.backend_name(), bad)
        """)
    env = _env()
    env.pop("NAVROS_BACKEND", None)
    r = subprocess.run([PY, "-c", code, os.path.join(ROOT, "scripts"), os.path.dirname(os.path.abspath(__file__))],
                       capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == "rclpy []", r.stdout + r.stderr


def test_loopback_config():
    from navros import netconfig
    env = {}
    netconfig.ensure_loopback_env(env)
    xml = env["CYCLONEDDS_URI"]
    assert 'NetworkInterface name="lo"' in xml and "<AllowMulticast>false" in xml
    assert '<Peer address="127.0.0.1"/>' in xml and "<ParticipantIndex>auto" in xml
    assert netconfig.MAX_AUTO_PARTICIPANT_INDEX >= 30
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    netconfig.ensure_loopback_env(env)
    assert "CYCLONEDDS_URI" not in env
    env = {"CYCLONEDDS_URI": "file:///x.xml"}
    netconfig.ensure_loopback_env(env)
    assert env["CYCLONEDDS_URI"] == "file:///x.xml"
    assert netconfig.domain_id(None, {"ROS_DOMAIN_ID": "7"}) == 7
    assert netconfig.domain_id(3, {"ROS_DOMAIN_ID": "7"}) == 3
    assert netconfig.domain_id(None, {}) == 0


# ---------------------------------------------------------------------------------------------
# hermetic runner


def _netns_facts():
    import socket
    return sorted(n for _, n in socket.if_nameindex()), os.environ.get("ROS_DOMAIN_ID")


def _boom():
    raise ValueError("boom from child")


def test_run_in_netns_isolates_and_reraises():
    ifaces, _ = run_in_netns(_netns_facts, timeout_s=10)
    if os.geteuid() == 0:
        assert ifaces == ["lo"]
    with pytest.raises(HermeticError, match="boom from child"):
        run_in_netns(_boom, timeout_s=10)


def _fallback_facts():
    from navros import netconfig
    return (os.environ.get("ROS_DOMAIN_ID"), str(100 + os.getpid() % 100),
            os.environ.get("CYCLONEDDS_URI") == netconfig.LOOPBACK_XML)


def test_fallback_when_unshare_is_refused(monkeypatch, capfd):
    import navros.hermetic as h

    def refuse():
        raise OSError(1, "Operation not permitted")

    monkeypatch.setattr(h, "unshare_net", refuse)
    monkeypatch.setenv("CYCLONEDDS_URI", "<CycloneDDS/>")  # even a user URI gives way to loopback
    dom, expected, pinned = run_in_netns(_fallback_facts, timeout_s=10)
    assert dom == expected and pinned
    assert "NOTICE: no private network namespace" in capfd.readouterr().err


def _timers_and_idle_cpu():
    navros.init()
    node = navros.create_node("timer_node")
    ticks = []
    node.create_timer(0.02, lambda: ticks.append(time.monotonic()))
    node.create_subscription(navros.get_message("std_msgs/msg/String"), "/idle", lambda m: None)
    c0, t0 = time.process_time(), time.monotonic()
    navros.spin_until(node, lambda: False, timeout_sec=1.0)
    cpu, wall = time.process_time() - c0, time.monotonic() - t0
    navros.shutdown()
    return len(ticks), cpu, wall


@pytest.mark.real_rclpy
def test_timers_fire_and_spin_does_not_busy_loop():
    n, cpu, wall = run_in_netns(_timers_and_idle_cpu, timeout_s=20)
    assert 40 <= n <= 51, n
    assert cpu < 0.25 * wall, (cpu, wall)


# ---------------------------------------------------------------------------------------------
# DDS: pub -> sub through real rclpy (a separate publisher process, so bytes cross the wire)

_PUBLISHER = textwrap.dedent("""\
    import json, sys, time, navros
    from navros.msgutil import set_message_fields
    ros_type, topic, values = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
    navros.init()
    node = navros.create_node("test_publisher")
    cls = navros.get_message(ros_type)
    pub = node.create_publisher(cls, topic, qos_depth=10)
    msg = cls()
    set_message_fields(msg, values)
    while True:          # until killed: the subscriber may still be discovering
        pub.publish(msg)
        time.sleep(0.05)
    """)


def _receive_from_publisher(ros_type, topic, values, n=3):
    proc = subprocess.Popen([PY, "-c", _PUBLISHER, ros_type, topic, json.dumps(values)], env=_env())
    try:
        navros.init()
        node = navros.create_node("test_subscriber")
        got = []
        node.create_subscription(navros.get_message(ros_type), topic, got.append)
        assert navros.spin_until(node, lambda: len(got) >= n, timeout_sec=10), "no data"
        out = [_plain(msgutil.message_to_ordereddict(m)) for m in got[:n]]
        navros.shutdown()
        return out
    finally:
        proc.kill()
        proc.wait()


INS_VALUES = {
    "header": {"stamp": {"sec": 1700000000, "nanosec": 123456789}, "frame_id": "enu"},
    "latitude": 0.9712345678901234, "longitude": 0.5432109876543210, "altitude": 10234.5,
    "velocity": {"x": 212.25, "y": -3.0e-7, "z": 1.5},
    "specific_force": {"x": 0.01, "y": -0.02, "z": 9.80665},
    "roll": 0.001, "pitch": -0.002, "yaw": 3.141592653589793,
    "platform_rate": {"x": 7.292115e-5, "y": 1e-300, "z": -0.0},
}

DIAG_VALUES = nk.DIAG_SAMPLE


@pytest.mark.parametrize("ros_type,values", [
    ("nav_correction_msgs/msg/InsSolution", INS_VALUES),
    ("diagnostic_msgs/msg/DiagnosticArray", DIAG_VALUES),
])
@pytest.mark.real_rclpy
def test_round_trip_exact_values(ros_type, values):
    got = run_in_netns(_receive_from_publisher, ros_type, "/test/round_trip", values, timeout_s=30)
    assert len(got) == 3
    for od in got:
        assert json.loads(json.dumps(od)) == values  # exact floats, order of fields
    if "platform_rate" in values:
        assert math.copysign(1.0, got[0]["platform_rate"]["z"]) == -1.0  # -0.0 kept


