"""Tests of the Python harness itself (scripts/navros): messages, DDS wire, topic tools, launcher.

Every DDS test runs inside `run_in_netns` (a fresh network namespace with only `lo`), so it is
hermetic; where unshare is refused the harness falls back to loopback with a unique domain and says
so. Run: `python3 -m pytest -q tests/python/test_harness.py` from the repo root.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

import navros
from navros import msgs
from navros.hermetic import HermeticError, run_in_netns
from navros.launch import launch, node_command

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CLI = os.path.join(ROOT, "scripts", "navros_cli")
PY = sys.executable

STANDARD = [
    "builtin_interfaces/msg/Time", "builtin_interfaces/msg/Duration", "std_msgs/msg/Header",
    "std_msgs/msg/String", "geometry_msgs/msg/Vector3", "geometry_msgs/msg/Point",
    "geometry_msgs/msg/Quaternion", "geometry_msgs/msg/Pose", "geometry_msgs/msg/PoseWithCovariance",
    "geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistWithCovariance",
    "geometry_msgs/msg/TwistWithCovarianceStamped", "geometry_msgs/msg/TwistStamped",
    "nav_msgs/msg/Odometry", "sensor_msgs/msg/NavSatFix", "sensor_msgs/msg/NavSatStatus",
    "diagnostic_msgs/msg/DiagnosticArray", "diagnostic_msgs/msg/DiagnosticStatus",
    "diagnostic_msgs/msg/KeyValue", "rosgraph_msgs/msg/Clock", "rcl_interfaces/msg/Log",
]
OURS = sorted(f"nav_correction_msgs/msg/{f[:-4]}" for f in os.listdir(os.path.join(ROOT, "msg"))
              if f.endswith(".msg"))


def _env(backend="cyclonedds"):
    """Environment of a harness subprocess: navros importable, on `backend` (the CLI is
    Cyclone's: its discovery reads Cyclone's builtin topics)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.path.join(ROOT, "scripts") + os.pathsep + env.get("PYTHONPATH", "")
    env["NAVROS_BACKEND"] = backend
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _plain(od):
    """message_to_ordereddict of a real rclpy message as JSON-able data: a byte field (rclpy
    gives bytes of length 1) as its int, as the Cyclone backend has it."""
    if isinstance(od, dict):
        return {k: _plain(v) for k, v in od.items()}
    if isinstance(od, list):
        return [_plain(v) for v in od]
    if isinstance(od, (bytes, bytearray)) and len(od) == 1:
        return od[0]
    return od


# ---------------------------------------------------------------------------------------------
# messages (no DDS)


def _sample_value(typ: str, i: int):
    base = typ.split("<")[0].split("[")[0]
    if base in ("double", "float"):
        return 0.5 + i
    if base == "boolean":
        return True
    if base in ("string",):
        return f"s{i}"
    return 1 + i % 7


@pytest.mark.parametrize("ros_type", STANDARD + OURS)
def test_message_defaults_kwargs_and_cdr_round_trip(ros_type):
    cls = msgs.get_message(ros_type)
    assert cls.__idl_typename__ == msgs.dds_type_name(ros_type)
    m = cls()
    kwargs = {}
    for i, (name, typ) in enumerate(cls.get_fields_and_field_types().items()):
        v = getattr(m, name)
        if "/" in typ and "sequence" not in typ and "[" not in typ:
            assert msgs.is_message(v), (name, v)
            sub = type(v)()
            kwargs[name] = sub
            continue
        if typ.startswith("sequence<"):
            assert v == [], name
            if "/" not in typ:
                kwargs[name] = [_sample_value(typ[9:-1], i), _sample_value(typ[9:-1], i + 1)]
            continue
        if typ.endswith("]"):
            n = int(typ[typ.rindex("[") + 1:-1])
            assert len(v) == n and all(x == 0 for x in v), name
            kwargs[name] = [_sample_value(typ, j) for j in range(n)]
            continue
        expected = {"double": 0.0, "float": 0.0, "boolean": False, "string": ""}.get(typ, 0)
        if ros_type == "geometry_msgs/msg/Quaternion" and name == "w":
            expected = 1.0
        assert v == expected and type(v) is type(expected), (name, v)
        kwargs[name] = _sample_value(typ, i)
    m2 = cls(**kwargs)
    for k, v in kwargs.items():
        assert getattr(m2, k) == v
    back = cls.deserialize(m2.serialize())
    assert back == m2
    assert m2.serialize()[:2] == b"\x00\x01"  # CDR little-endian, XCDR1 encapsulation


def test_standard_constants_and_nested_defaults():
    NavSatFix = msgs.get_message("sensor_msgs/msg/NavSatFix")
    NavSatStatus = msgs.get_message("sensor_msgs/NavSatStatus")
    assert NavSatStatus.STATUS_NO_FIX == -1 and NavSatStatus.STATUS_GBAS_FIX == 2
    assert NavSatStatus.SERVICE_GALILEO == 8
    assert NavSatFix.COVARIANCE_TYPE_KNOWN == 3
    fix = NavSatFix()
    assert fix.position_covariance == [0.0] * 9 and fix.header.stamp.sec == 0
    DS = msgs.get_message("diagnostic_msgs/msg/DiagnosticStatus")
    assert (DS.OK, DS.WARN, DS.ERROR, DS.STALE) == (0, 1, 2, 3)
    Log = msgs.get_message("rcl_interfaces/msg/Log")
    assert Log.INFO == 20 and list(Log.get_fields_and_field_types())[0] == "stamp"
    odom = msgs.get_message("nav_msgs/msg/Odometry")()
    assert odom.pose.pose.orientation.w == 1.0 and len(odom.twist.covariance) == 36
    assert list(msgs.get_message("nav_msgs/msg/Odometry").get_fields_and_field_types()) == [
        "header", "child_frame_id", "pose", "twist"]
    assert msgs.get_message("std_msgs/msg/Header").get_fields_and_field_types() == {
        "stamp": "builtin_interfaces/Time", "frame_id": "string"}


def test_dds_type_names():
    Ins = msgs.get_message("nav_correction_msgs/msg/InsSolution")
    assert Ins.__idl_typename__ == "nav_correction_msgs::msg::dds_::InsSolution_"
    assert msgs.get_message("nav_correction_msgs/InsSolution") is Ins
    assert msgs.ros_type_from_dds("std_msgs::msg::dds_::Header_") == "std_msgs/msg/Header"
    assert msgs.ros_type_from_dds("DCPSParticipant") is None
    Ins.__idl__.populate()
    assert Ins.__idl__.keyless  # unkeyed, as ROS 2 types are
    with pytest.raises(LookupError):
        msgs.get_message("nav_correction_msgs/msg/NoSuchThing")


def test_msg_parser():
    text = textwrap.dedent("""\
        # a comment line
        int8 A=-3            # constant, no spaces
        uint16 B = 0x10      # hex constant with spaces
        string NAME="a # b"  # '#' inside quotes stays
        bool FLAG=true
        float64 PI=3.25
        Header header
        string<=5 short "abc"
        float64[3] xyz [1.0, 2.0, 3.0]
        int32[<=4] bounded
        uint8[] blob
        Inner inner
        Inner[2] pair
        bool on true
        char c
        byte b 7
        """)
    msgs.register_message("test_pkg/Inner", "float32 v 1.5\n")
    msgs.register_message("test_pkg/Outer", text)
    spec = msgs.parse_msg(text, "test_pkg", "Outer")
    assert [c.name for c in spec.constants] == ["A", "B", "NAME", "FLAG", "PI"]
    assert [f.name for f in spec.fields] == ["header", "short", "xyz", "bounded", "blob", "inner",
                                             "pair", "on", "c", "b"]
    Outer = msgs.get_message("test_pkg/msg/Outer")
    assert (Outer.A, Outer.B, Outer.NAME, Outer.FLAG, Outer.PI) == (-3, 16, "a # b", True, 3.25)
    o = Outer()
    assert o.short == "abc" and o.xyz == [1.0, 2.0, 3.0] and o.bounded == [] and o.blob == []
    assert o.inner.v == 1.5 and [p.v for p in o.pair] == [1.5, 1.5] and o.on is True
    assert o.c == 0 and o.b == 7
    types = Outer.get_fields_and_field_types()
    assert types["short"] == "string<5>" and types["bounded"] == "sequence<int32, 4>"
    assert types["xyz"] == "double[3]" and types["header"] == "std_msgs/Header"
    assert types["inner"] == "test_pkg/Inner" and types["b"] == "octet"
    o.bounded = [1, 2, 3]
    o.header.frame_id = "f"
    assert Outer.deserialize(o.serialize()) == o
    for bad in ["int8 X=300", "float64[3] v [1.0]", "foo bar baz qux", "string<=2 s \"abc\"",
                "Inner x 3"]:
        with pytest.raises(msgs.MsgParseError):
            msgs.parse_msg(bad, "p", "Bad")


def test_set_message_fields_ordereddict_yaml_and_pickle():
    import pickle
    DA = msgs.get_message("diagnostic_msgs/msg/DiagnosticArray")
    d = DA()
    msgs.set_message_fields(d, {"header": {"stamp": "now", "frame_id": "base"},
                                "status": [{"level": 2, "name": "nav", "values": [
                                    {"key": "nis", "value": "1.5"}]}, {"name": "empty"}]})
    assert d.header.stamp.sec > 1_600_000_000 and d.status[0].values[0].key == "nis"
    od = msgs.message_to_ordereddict(d)
    assert list(od) == ["header", "status"] and od["status"][1]["values"] == []
    assert pickle.loads(pickle.dumps(d)) == d
    text = msgs.message_to_yaml(d)
    assert "status:\n- level: 2\n  name: nav\n  message: ''\n" in text
    assert "  values:\n  - key: nis\n    value: '1.5'\n" in text  # yaml quotes number-like text
    assert "- level: 0\n  name: empty\n  message: ''\n  hardware_id: ''\n  values: []\n" in text
    V = msgs.get_message("geometry_msgs/msg/Vector3")
    assert "".join(msgs._emit(msgs.message_to_ordereddict(V(x=1.0, y=-2.5)), 0)) == \
        msgs.message_to_yaml(V(x=1.0, y=-2.5)) == "x: 1.0\ny: -2.5\nz: 0.0\n"
    with pytest.raises(AttributeError):
        msgs.set_message_fields(V(), {"w": 1.0})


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


def test_timers_fire_and_spin_does_not_busy_loop(backend):
    n, cpu, wall = run_in_netns(_timers_and_idle_cpu, timeout_s=20, backend=backend)
    assert 40 <= n <= 51, n
    assert cpu < 0.25 * wall, (cpu, wall)


def test_topic_name_resolution():
    from navros._cyclone import resolve_topic
    assert resolve_topic("ins/solution", "", "n") == "/ins/solution"
    assert resolve_topic("ins/solution", "/sim", "n") == "/sim/ins/solution"
    assert resolve_topic("/abs", "/sim", "n") == "/abs"
    assert resolve_topic("~/status", "/sim", "node") == "/sim/node/status"
    assert resolve_topic("/a", "/", "n", {"/a": "/b"}) == "/b"


# ---------------------------------------------------------------------------------------------
# DDS: pub -> sub through Cyclone (a separate publisher process, so bytes cross the wire)

_PUBLISHER = textwrap.dedent("""\
    import json, sys, time, navros
    from navros.msgs import set_message_fields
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
    # the publisher process speaks this process's backend
    proc = subprocess.Popen([PY, "-c", _PUBLISHER, ros_type, topic, json.dumps(values)],
                            env=_env(navros.backend_name()))
    try:
        navros.init()
        node = navros.create_node("test_subscriber")
        got = []
        node.create_subscription(navros.get_message(ros_type), topic, got.append)
        assert navros.spin_until(node, lambda: len(got) >= n, timeout_sec=10), "no data"
        out = [_plain(msgs.message_to_ordereddict(m)) for m in got[:n]]
        navros.shutdown()
        return out, navros.backend_name()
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

DIAG_VALUES = {
    "header": {"stamp": {"sec": 5, "nanosec": 6}, "frame_id": ""},
    "status": [
        {"level": 1, "name": "nav_correction: estimator", "message": "window shrunk",
         "hardware_id": "ins0", "values": [{"key": "nis", "value": "2.25"},
                                           {"key": "window", "value": "40"}]},
        {"level": 0, "name": "empty", "message": "", "hardware_id": "", "values": []},
    ],
}


@pytest.mark.parametrize("ros_type,values", [
    ("nav_correction_msgs/msg/InsSolution", INS_VALUES),
    ("diagnostic_msgs/msg/DiagnosticArray", DIAG_VALUES),
])
def test_round_trip_exact_values(ros_type, values, backend):
    got, spoke = run_in_netns(_receive_from_publisher, ros_type, "/test/round_trip", values,
                              timeout_s=30, backend=backend)
    assert spoke == backend
    assert len(got) == 3
    for od in got:
        assert json.loads(json.dumps(od)) == values  # exact floats, order of fields
    if "platform_rate" in values:
        assert math.copysign(1.0, got[0]["platform_rate"]["z"]) == -1.0  # -0.0 kept


# ---------------------------------------------------------------------------------------------
# topic tools (CLI as a subprocess inside the namespace)


def _echo_once():
    # the CLI (Cyclone) echoes what this process publishes: under real rclpy, across DDS vendors
    echo = subprocess.Popen([PY, CLI, "topic", "echo", "/diagnostics", "--once", "--timeout", "15"],
                            env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    navros.init()
    node = navros.create_node("echo_feeder")
    DA = navros.get_message("diagnostic_msgs/msg/DiagnosticArray")
    pub = node.create_publisher(DA, "/diagnostics")
    msg = DA()
    msgs.set_message_fields(msg, DIAG_VALUES)
    deadline = time.monotonic() + 15
    while echo.poll() is None and time.monotonic() < deadline:
        pub.publish(msg)
        time.sleep(0.05)
    out, err = echo.communicate(timeout=10)
    navros.shutdown()
    return echo.returncode, out, err


def test_topic_echo_once_format(backend):
    rc, out, err = run_in_netns(_echo_once, timeout_s=40, backend=backend)
    assert rc == 0, err
    assert out == textwrap.dedent("""\
        header:
          stamp:
            sec: 5
            nanosec: 6
          frame_id: ''
        status:
        - level: 1
          name: 'nav_correction: estimator'
          message: window shrunk
          hardware_id: ins0
          values:
          - key: nis
            value: '2.25'
          - key: window
            value: '40'
        - level: 0
          name: empty
          message: ''
          hardware_id: ''
          values: []
        ---
        """)


def _pub_to_sub_and_list():
    navros.init()
    node = navros.create_node("pub_listener")
    Tw = navros.get_message("geometry_msgs/msg/TwistStamped")
    got = []
    node.create_subscription(Tw, "/gnss/velocity_twist", got.append)
    pub = subprocess.Popen(
        [PY, CLI, "topic", "pub", "/gnss/velocity_twist", "geometry_msgs/msg/TwistStamped",
         "{header: {stamp: now, frame_id: gnss}, twist: {linear: {x: 1.25, y: -2}}}",
         "-r", "20", "-t", "5"],
        env=_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ok = navros.spin_until(node, lambda: len(got) >= 5, timeout_sec=10)
    pub_out = pub.communicate(timeout=10)[0]
    # now topic list -t against a publisher that stays up
    Ins = navros.get_message("nav_correction_msgs/msg/InsSolution")
    node.create_publisher(Ins, "/ins/solution")
    lst = _list_until("/ins/solution")
    stamps = [m.header.stamp.sec for m in got]
    first = _plain(msgs.message_to_ordereddict(got[0])) if got else None
    navros.shutdown()
    return ok, pub.returncode, pub_out, first, stamps, lst.returncode, lst.stdout


def test_topic_pub_to_subscriber_and_topic_list(backend):
    # the CLI (Cyclone) publishes to and lists this process's endpoints: under real rclpy, across
    # DDS vendors
    ok, rc, pub_out, first, stamps, lrc, listing = run_in_netns(_pub_to_sub_and_list, timeout_s=50,
                                                                backend=backend)
    assert ok and rc == 0, pub_out
    assert "publishing #5:" in pub_out
    assert first["twist"]["linear"] == {"x": 1.25, "y": -2.0, "z": 0.0}
    assert first["header"]["frame_id"] == "gnss"
    assert all(abs(s - time.time()) < 60 for s in stamps)  # 'now' filled in
    assert lrc == 0
    lines = listing.splitlines()
    assert "/ins/solution [nav_correction_msgs/msg/InsSolution]" in lines
    assert "/gnss/velocity_twist [geometry_msgs/msg/TwistStamped]" in lines  # our subscription


def _list_until(topic, python=PY):
    """`navros_cli topic list -t` under `python`: a fresh participant of another vendor may need
    Fast DDS's next announcement (up to ~3 s here) to see this process's endpoints, so list again
    until `topic` shows, up to 5 times."""
    env = _env()
    env.pop("NAVROS_CLI_REEXEC", None)
    for _ in range(5):
        lst = subprocess.run([python, CLI, "topic", "list", "-t", "--spin-time", "1.0"], env=env,
                             capture_output=True, text=True, timeout=30)
        if lst.returncode != 0 or f"{topic} [" in lst.stdout:
            break
    return lst


def _list_under(python):
    navros.init()
    node = navros.create_node("lister")
    node.create_publisher(navros.get_message("nav_correction_msgs/msg/InsSolution"), "/ins/solution")
    lst = _list_until("/ins/solution", python)
    navros.shutdown()
    return lst.returncode, lst.stdout, lst.stderr


def test_issue12_navros_cli_runs_under_a_python_without_the_harness_modules():
    """The official CI's python3 had cyclonedds; a fresh machine's has not (scripts/test.sh
    installs it into the venv only), and `scripts/navros_cli` run by its shebang died with
    "No module named 'cyclonedds'". It now re-runs itself under target/jazzy-venv. Here: the
    venv's base interpreter, which has the venv's packages only if the machine's python does."""
    base = os.path.join(sys.base_prefix, "bin", "python3")
    assert os.path.exists(base), base
    rc, out, err = run_in_netns(_list_under, base, timeout_s=60, backend="cyclonedds")
    assert rc == 0, err
    assert "/ins/solution [nav_correction_msgs/msg/InsSolution]" in out.splitlines(), (out, err)


def _hz_50():
    pub = subprocess.Popen(
        [PY, CLI, "topic", "pub", "/rate_test", "std_msgs/msg/String", "{data: tick}", "-r", "50"],
        env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    try:
        time.sleep(0.5)
        hz = subprocess.run([PY, CLI, "topic", "hz", "/rate_test", "--duration", "3.3"], env=_env(),
                            capture_output=True, text=True, timeout=30)
    finally:
        pub.send_signal(signal.SIGINT)
        pub.wait(10)
    return hz.returncode, hz.stdout, hz.stderr


def test_topic_hz_of_50hz_publisher():
    rc, out, err = run_in_netns(_hz_50, timeout_s=40)
    assert rc == 0, err
    rates = [float(l.split(":")[1]) for l in out.splitlines() if l.startswith("average rate:")]
    assert rates, out
    assert 45.0 <= rates[-1] <= 55.0, out
    assert "\tmin: " in out and " std dev: " in out and " window: " in out


# ---------------------------------------------------------------------------------------------
# launcher


_DUMMY = textwrap.dedent("""\
    import signal, sys, time
    stop = []
    signal.signal(signal.SIGINT, lambda *a: stop.append(1))
    print("args", " ".join(sys.argv[1:]), flush=True)
    i = 0
    while not stop:
        print("tick", i, flush=True)
        i += 1
        time.sleep(0.1)
    print("got SIGINT, bye", flush=True)
    """)


class _Sink:
    def __init__(self):
        self.lines = []

    def write(self, s):
        self.lines.extend(l for l in s.splitlines() if l)

    def flush(self):
        pass


def test_node_command_line():
    cmd = node_command({"executable": "target/release/platform_sim", "name": "platform_sim",
                        "namespace": "/sim", "arguments": ["--verbose"],
                        "parameters": ["config/platform_sim.yaml", {"rate_hz": 50, "ok": True,
                                                                   "nest": {"a": 1.5}}],
                        "remappings": {"/a": "/b"}})
    assert cmd == ["target/release/platform_sim", "--verbose", "--ros-args",
                   "-r", "__node:=platform_sim", "-r", "__ns:=/sim",
                   "--params-file", "config/platform_sim.yaml",
                   "-p", "rate_hz:=50", "-p", "ok:=true", "-p", "nest.a:=1.5", "-r", "/a:=/b"]


def test_launcher_prefixes_output_and_stops_both():
    sink = _Sink()
    desc = {"launch": [
        {"arg": {"name": "greeting", "default": "hello"}},
        {"node": {"executable": PY, "name": "alpha", "arguments": ["-c", _DUMMY, "$(var greeting)"],
                  "parameters": [{"k": 1}]}},
        {"node": {"executable": PY, "name": "beta", "arguments": ["-c", _DUMMY, "x"],
                  "env": {"DUMMY": "1"}}},
    ]}
    h = launch(desc, extra_args=["greeting:=hi"], shutdown_timeout=3.0, out=sink)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and not (
            any(l.startswith("[alpha] tick") for l in sink.lines)
            and any(l.startswith("[beta] tick") for l in sink.lines)):
        time.sleep(0.05)
    t0 = time.monotonic()
    rc = h.stop()
    took = time.monotonic() - t0
    assert rc == 0 and took < 3.0, (took, sink.lines)
    assert h.returncodes == {"alpha": 0, "beta": 0}
    assert "[alpha] args hi --ros-args -r __node:=alpha -p k:=1" in sink.lines
    assert "[alpha] got SIGINT, bye" in sink.lines and "[beta] got SIGINT, bye" in sink.lines
    assert any("[alpha]: process has finished cleanly" in l for l in sink.lines)


def test_launcher_required_exit_stops_others_and_escalates():
    sink = _Sink()
    stubborn = "import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n" \
               "print('stubborn up', flush=True)\ntime.sleep(60)\n"
    desc = {"launch": [
        {"node": {"executable": PY, "name": "worker", "arguments": ["-c", _DUMMY, "w"]}},
        {"node": {"executable": PY, "name": "stubborn", "arguments": ["-c", stubborn]}},
        {"node": {"executable": PY, "name": "main", "required": True,
                  "arguments": ["-c", "import time, sys; time.sleep(0.8); sys.exit(3)"]}},
    ]}
    t0 = time.monotonic()
    h = launch(desc, shutdown_timeout=1.0, out=sink)
    rc = h.wait(timeout=15)
    took = time.monotonic() - t0
    assert rc == 1, sink.lines
    codes = h.returncodes
    assert codes["main"] == 3 and codes["worker"] == 0
    assert codes["stubborn"] == -signal.SIGTERM  # ignored SIGINT, ended by SIGTERM
    assert took < 6.0
    assert any("process has died" in l and "exit code 3" in l for l in sink.lines)
    assert "[worker] got SIGINT, bye" in sink.lines


def test_launch_cli_yaml(tmp_path):
    f = tmp_path / "two.yaml"
    f.write_text(textwrap.dedent(f"""\
        launch:
          - node: {{executable: {PY}, name: one, required: true,
                    arguments: ["-c", "import time; print('one ran'); time.sleep(0.7)"]}}
          - node: {{executable: {PY}, name: two, arguments: ["-c", {json.dumps(_DUMMY)}, "t"]}}
        """))
    r = subprocess.run([PY, CLI, "launch", str(f), "--shutdown-timeout", "2"], env=_env(),
                       capture_output=True, text=True, timeout=20)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "[one] one ran" in r.stdout and "[two] got SIGINT, bye" in r.stdout
