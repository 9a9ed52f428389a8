"""scripts/navros_cli on real rclpy — `topic echo / pub / list / hz`, `param`, `launch` — for users
without a ROS 2 install (the PyPI Jazzy wheels have rclpy but no ros2cli or launch). Short: each
test runs the CLI as a subprocess inside its own network namespace.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

import navros
from navros import msgutil
from navros.hermetic import run_in_netns
from navros.launch import launch, node_command
import nodekit as nk

pytestmark = pytest.mark.real_rclpy

ROOT = nk.ROOT
CLI = os.path.join(ROOT, "scripts", "navros_cli")
PY = sys.executable

DIAG_VALUES = nk.DIAG_SAMPLE


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.path.join(ROOT, "scripts") + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONUNBUFFERED"] = "1"
    env.pop("NAVROS_BACKEND", None)
    return env


_plain = nk.plain


def _list_until(topic, python=PY, spins_s=(1.0, 2.0, 4.0, 4.0, 4.0)):
    """`navros_cli topic list -t` under `python`, again until `topic` shows (Fast DDS discovery
    of a fresh participant: 0.1–2.7 s idle). Each try spins longer: five 1 s tries all missed the
    listener's topics once on a loaded machine (a cold run beside a build)."""
    env = _env()
    env.pop("NAVROS_CLI_REEXEC", None)
    for spin_s in spins_s:
        lst = subprocess.run([python, CLI, "topic", "list", "-t", "--spin-time", str(spin_s)], env=env,
                             capture_output=True, text=True, timeout=30)
        if lst.returncode != 0 or f"{topic} [" in lst.stdout:
            break
    return lst


# ---------------------------------------------------------------------------------------------
def _echo_once():
    echo = subprocess.Popen([PY, CLI, "topic", "echo", "/diagnostics", "--once", "--timeout", "15"],
                            env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    navros.init()
    node = navros.create_node("echo_feeder")
    DA = navros.get_message("diagnostic_msgs/msg/DiagnosticArray")
    pub = node.create_publisher(DA, "/diagnostics")
    msg = DA()
    msgutil.set_message_fields(msg, DIAG_VALUES)
    deadline = time.monotonic() + 15
    while echo.poll() is None and time.monotonic() < deadline:
        pub.publish(msg)
        time.sleep(0.05)
    out, err = echo.communicate(timeout=10)
    navros.shutdown()
    return echo.returncode, out, err


def test_topic_echo_once_prints_what_ros2_topic_echo_prints():
    rc, out, err = run_in_netns(_echo_once, timeout_s=40)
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


# ---------------------------------------------------------------------------------------------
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
    ok = navros.spin_until(node, lambda: len(got) >= 5, timeout_sec=15)
    pub_out = pub.communicate(timeout=10)[0]
    Ins = navros.get_message("nav_correction_msgs/msg/InsSolution")
    node.create_publisher(Ins, "/ins/solution")
    lst = _list_until("/ins/solution")
    stamps = [m.header.stamp.sec for m in got]
    first = _plain(msgutil.message_to_ordereddict(got[0])) if got else None
    navros.shutdown()
    return ok, pub.returncode, pub_out, first, stamps, lst.returncode, lst.stdout


def test_topic_pub_reaches_a_subscriber_and_topic_list_shows_types():
    ok, rc, pub_out, first, stamps, lrc, listing = run_in_netns(_pub_to_sub_and_list, timeout_s=90)
    assert ok and rc == 0, pub_out
    assert "publishing #5:" in pub_out
    assert first["twist"]["linear"] == {"x": 1.25, "y": -2.0, "z": 0.0}
    assert first["header"]["frame_id"] == "gnss"
    assert all(abs(s - time.time()) < 60 for s in stamps)  # 'now' filled in
    assert lrc == 0
    lines = listing.splitlines()
    assert "/ins/solution [nav_correction_msgs/msg/InsSolution]" in lines, listing
    assert "/gnss/velocity_twist [geometry_msgs/msg/TwistStamped]" in lines, listing  # our subscription


# ---------------------------------------------------------------------------------------------
def _hz_50():
    pub = subprocess.Popen(
        [PY, CLI, "topic", "pub", "/rate_test", "std_msgs/msg/String", "{data: tick}", "-r", "50"],
        env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    try:
        hz = subprocess.run([PY, CLI, "topic", "hz", "/rate_test", "--duration", "4.3"], env=_env(),
                            capture_output=True, text=True, timeout=40)
    finally:
        pub.send_signal(signal.SIGINT)
        pub.wait(10)
    return hz.returncode, hz.stdout, hz.stderr


def test_topic_hz_of_a_50hz_publisher():
    rc, out, err = run_in_netns(_hz_50, timeout_s=60)
    assert rc == 0, err
    rates = [float(l.split(":")[1]) for l in out.splitlines() if l.startswith("average rate:")]
    assert rates, out + err
    assert 45.0 <= rates[-1] <= 55.0, out
    assert "\tmin: " in out and " std dev: " in out and " window: " in out


# ---------------------------------------------------------------------------------------------
@nk.reaped
def _param_case():
    node_proc = nk.NodeProcess("nav_correction_node", [])
    cli = [PY, CLI]

    def run(*args):
        p = subprocess.run([*cli, *args], capture_output=True, text=True, timeout=60, env=_env())
        return p.returncode, p.stdout + p.stderr
    out = dict(set=run("param", "set", "/nav_correction_node", "filter.estimator", "adaptive"),
               get=run("param", "get", "/nav_correction_node", "filter.estimator"),
               refused=run("param", "set", "/nav_correction_node", "filter.jazwinski.window", "0"),
               describe=run("param", "describe", "/nav_correction_node", "qos_depth"),
               listed=run("param", "list", "/nav_correction_node"))
    out["alive"] = node_proc.alive()
    node_proc.stop()
    return out


def test_param_set_get_describe_list_against_the_node():
    r = run_in_netns(_param_case, timeout_s=150)
    assert r["set"] == (0, "Set parameter successful\n"), r["set"]
    assert r["get"] == (0, "String value is: adaptive\n"), r["get"]
    rc, text = r["refused"]
    assert rc == 1 and "Setting parameter failed" in text and "filter.jazwinski.window" in text, r["refused"]
    rc, text = r["describe"]
    assert rc == 0 and "Parameter name: qos_depth" in text and "Read only: true" in text, r["describe"]
    rc, text = r["listed"]
    assert rc == 0 and text.startswith("/nav_correction_node:\n") and "  filter.estimator\n" in text, r["listed"]
    assert r["alive"]


# ---------------------------------------------------------------------------------------------
def _list_under(python):
    navros.init()
    node = navros.create_node("lister")
    node.create_publisher(navros.get_message("nav_correction_msgs/msg/InsSolution"), "/ins/solution")
    lst = _list_until("/ins/solution", python)
    navros.shutdown()
    return lst.returncode, lst.stdout, lst.stderr


def test_navros_cli_runs_under_a_python_without_rclpy():
    """A fresh machine's python3 has no rclpy (scripts/test.sh installs the wheels into the venv
    only): `scripts/navros_cli` run by its shebang re-runs itself under target/jazzy-venv. Here:
    the venv's base interpreter, which has the venv's packages only if the machine's python does."""
    base = os.path.join(sys.base_prefix, "bin", "python3")
    assert os.path.exists(base), base
    rc, out, err = run_in_netns(_list_under, base, timeout_s=60)
    assert rc == 0, err
    assert "/ins/solution [nav_correction_msgs/msg/InsSolution]" in out.splitlines(), (out, err)


# ---------------------------------------------------------------------------------------------
# launch (no DDS)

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


def test_launch_node_command_line():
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
