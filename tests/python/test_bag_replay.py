"""The bit-exact replay check (issue 22, item 4; ArduPilot's standard): a flight recorded from the
live node replays offline to the same outputs, message for message, field for field.

End to end (real rclpy, in a fresh network namespace like every node test): scripts/bag_record.py
(rclpy, raw reliable keep_last(10000) subscriptions, written with rosbags as a rosbag2 MCAP bag)
records the node's five inputs, its outputs, /sim/truth and /clock while platform_sim plays
`manoeuvres` into nav_correction_node (the node's defaults). The recorder and the node start
first; the simulator plays once the recorder's subscriptions have matched the node's outputs and
every simulator topic has a subscriber. Then `navc replay --bag BAG --out-bag OUT` (the node's
defaults too) and scripts/check_replay.py compare /nav/corrected, /nav/odometry,
/nav/error_estimate, /nav/fix and /tf message by message: tolerance 0 (floats by their bits).

Without DDS: check_replay.py's comparison on tiny bags written with rosbags (identical; one field
one ulp off; not a bag; a bag without the outputs).
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np
import pytest

import nodekit as nk

ROOT = nk.ROOT
SCRIPTS = os.path.join(ROOT, "scripts")
BAG_RECORD = os.path.join(SCRIPTS, "bag_record.py")
CHECK_PY = os.path.join(SCRIPTS, "check_replay.py")
CHECK_SH = os.path.join(SCRIPTS, "check_replay.sh")
sys.path.insert(0, SCRIPTS)
import bag_record  # noqa: E402
import check_replay  # noqa: E402

OUTPUTS = check_replay.OUTPUT_TOPICS
DURATION_S = 60.0
RATE_FACTOR = 10.0      # 100 Hz INS → 1 kHz INS, 1 kHz pick-offs, 2 kHz node output (6 s of play)
SIM_TOPICS = ["/ins/solution", "/gnss/velocity", "/doppler/velocity", "/gyro/precession_angles", "/gnss/fix", "/sim/truth", "/clock"]
# sim log "sent ins N precession N diss N gnss N fix N truth N" → the recorded topic
SENT_TOPIC = {"ins": "/ins/solution", "precession": "/gyro/precession_angles", "diss": "/doppler/velocity",
              "gnss": "/gnss/velocity", "fix": "/gnss/fix", "truth": "/sim/truth"}


def _navc() -> str:
    return nk.binary("navc")


def _has_bag_replay() -> bool:
    return check_replay.has_bag_replay(_navc())


# ------------------------------------------------------------------------------------------------
# end to end: platform_sim → nav_correction_node, recorded; replayed offline

@nk.reaped
def _record_flight(out_dir: str, duration_s: float, rate_factor: float, node_args=(), outputs=tuple(OUTPUTS)) -> dict:
    """In the test's network namespace: the recorder (the default topics but only `outputs` of
    the compared outputs) and the node (`node_args` after --ros-args), then the simulator; the
    bag closed once the node has stopped."""
    bag = os.path.join(out_dir, "flight")
    ready = os.path.join(out_dir, "recorder.ready")
    rec_log = open(os.path.join(out_dir, "recorder.log"), "w+")
    t0 = time.monotonic()
    counts_file = os.path.join(out_dir, "recorder_counts.json")
    topics = [t for t in bag_record.DEFAULT_TOPICS if t in outputs or t not in OUTPUTS]
    rec = subprocess.Popen([sys.executable, BAG_RECORD, "-o", bag, "--topics", *topics, "--wait-for", *outputs, "/diagnostics", "--ready-file", ready,
                            "--counts-file", counts_file],
                           stdout=rec_log, stderr=subprocess.STDOUT)
    try:
        node = nk.NodeProcess("nav_correction_node", list(node_args))
        end = time.monotonic() + 30.0
        while not os.path.exists(ready) and rec.poll() is None and node.alive() and time.monotonic() < end:
            time.sleep(0.02)
        rec_log.seek(0)
        assert os.path.exists(ready), f"the recorder's subscriptions never matched the node's outputs:\n{rec_log.read()}\n{node.output()}"
        matched_s = time.monotonic() - t0
        # every simulator topic must have a subscriber (the recorder's; the node's on its inputs) before it plays
        sim = nk.NodeProcess("platform_sim", ["-p", "scenario:=manoeuvres", "-p", f"duration_s:={duration_s}", "-p", f"rate_factor:={rate_factor}",
                                              "-p", "qos_depth:=1000", "-p", "truth_decimation:=10", "-p", "wait_for_subscriber_s:=20.0",
                                              "-p", f"wait_for_topics:=[{', '.join(SIM_TOPICS)}]"])
        t_sim = time.monotonic()
        sim.proc.wait(timeout=duration_s / rate_factor + 40.0)
        sim_wall = time.monotonic() - t_sim
        # the node's last outputs reach the recorder (one corrected and one odometry per INS), then
        # the node stops
        def recorded():
            try:
                with open(counts_file, encoding="utf-8") as f:
                    return json.load(f)
            except (OSError, ValueError):
                return {}
        end = time.monotonic() + 20.0
        while time.monotonic() < end and rec.poll() is None:
            c = recorded()
            n_ins = c.get("/ins/solution", 0)
            if n_ins and all(c.get(t) == n_ins for t in ("/nav/corrected", "/nav/odometry", "/nav/fix", "/tf") if t in outputs):
                break
            time.sleep(0.02)
        assert node.alive(), node.output()
        node.stop()
        rec.send_signal(signal.SIGINT)
        rec.wait(timeout=20.0)
    finally:
        if rec.poll() is None:
            rec.kill()
            rec.wait()
    rec_log.seek(0)
    return dict(bag=bag, rec_rc=rec.returncode, rec_log=rec_log.read(), sim_rc=sim.proc.returncode, sim_log=sim.output(),
                node_log=node.output(), matched_s=matched_s, sim_wall=sim_wall, wall=time.monotonic() - t0)


# the node's settings of a flight: name -> the node's parameter file text (None: the node's defaults).
# `compensation_off`: without the compact compensation (filter.compensation, on by default), the
# one consumer of the precession angles in manoeuvres (no autonomous mode); see the replay test.
NODE_SETTINGS = {
    "defaults": None,
    "compensation_off": "nav_correction_node:\n  ros__parameters:\n    filter:\n      compensation:\n        enabled: false\n",
}
# The tolerance each setting is held to (None: bit for bit). Both bit for bit since the
# compensation takes each pick-off with the flight of its own stamp and corrects an INS sample from
# the state of its fusion horizon (before: the node's outputs depended on when a pick-off arrived
# relative to the INS samples, 4.6e-9 on a ~100 (m/s)² twist covariance entry; docs/check_replay.md).
TOLERANCE = {"defaults": None, "compensation_off": None}
# The outputs each setting's flight records and compares: /nav/fix and /tf (issue 23: one each per
# INS, built from the same corrected sample as /nav/odometry) once, with the defaults: comparing
# their 45 fields × 6000 messages costs ~6 s of this suite per flight.
COMPARED = {"defaults": OUTPUTS, "compensation_off": ["/nav/corrected", "/nav/odometry", "/nav/error_estimate"]}
_FLIGHTS = {}


def _flight(settings: str) -> dict:
    """The flight of `settings`, recorded once per worker."""
    from navros.hermetic import run_in_netns
    import conftest
    conftest._need_rclpy()
    if settings not in _FLIGHTS:
        out_dir = tempfile.mkdtemp(prefix=f"navc-bag-{settings}-")
        params = None
        if NODE_SETTINGS[settings] is not None:
            params = os.path.join(out_dir, "node_params.yaml")
            with open(params, "w", encoding="utf-8") as f:
                f.write(NODE_SETTINGS[settings])
        t0 = time.monotonic()
        r = run_in_netns(_record_flight, out_dir, DURATION_S, RATE_FACTOR, ["--params-file", params] if params else [],
                         COMPARED[settings], timeout_s=DURATION_S / RATE_FACTOR + 90)
        r["record_wall"] = time.monotonic() - t0
        r["params"] = params
        _FLIGHTS[settings] = r
    return _FLIGHTS[settings]


@pytest.fixture(scope="module")
def flight():
    """A flight through the node with its defaults."""
    return _flight("defaults")


def _sent(sim_log: str) -> dict:
    m = re.search(r"sent ins (\d+) precession (\d+) diss (\d+) gnss (\d+) fix (\d+) truth (\d+); (\d+) publish failures", sim_log)
    assert m, sim_log[-2000:]
    keys = ["ins", "precession", "diss", "gnss", "fix", "truth", "failed"]
    return dict(zip(keys, map(int, m.groups())))


def _bag_counts_and_order(bag: str):
    """Messages per topic, and per topic the samples (index, stamp, stamp before) whose header
    stamp goes back, in the bag's log_time order."""
    from pathlib import Path
    from rosbags.highlevel import AnyReader
    counts, back, last = {}, {}, {}
    with AnyReader([Path(bag)]) as r:
        for c, _t, raw in r.messages():
            m = r.deserialize(raw, c.msgtype)
            i = counts[c.topic] = counts.get(c.topic, 0) + 1
            h = getattr(m, "header", None)
            if h is None:
                continue
            st = h.stamp.sec * 1_000_000_000 + h.stamp.nanosec
            if st < last.get(c.topic, st):
                back.setdefault(c.topic, []).append((i - 1, st * 1e-9, last[c.topic] * 1e-9))
            last[c.topic] = st
    return counts, back


@pytest.mark.real_rclpy
def test_recorder_loses_nothing_the_simulator_sent_or_the_node_published(flight):
    """issue 22: every input the simulator sent is in the bag (counted against its own log), every
    INS gave one /nav/corrected and one /nav/odometry in it, nothing the node refused, and every
    topic is in its publisher's order (header stamps never go back)."""
    r = flight
    assert r["sim_rc"] == 0, r["sim_log"][-3000:]
    assert r["rec_rc"] == 0, r["rec_log"]
    sent = _sent(r["sim_log"])
    counts, back = _bag_counts_and_order(r["bag"])
    print(f"\nrecorded {DURATION_S:.0f} s of manoeuvres at {RATE_FACTOR:.0f}x: {r['record_wall']:.1f} s wall (recorder matched the node "
          f"in {r['matched_s']:.2f} s, simulator {r['sim_wall']:.2f} s); bag: " + ", ".join(f"{t} {n}" for t, n in sorted(counts.items())))
    assert sent["failed"] == 0 and sent["ins"] == round(DURATION_S * 100), sent
    assert {SENT_TOPIC[k]: counts.get(SENT_TOPIC[k], 0) for k in SENT_TOPIC} == {SENT_TOPIC[k]: sent[k] for k in SENT_TOPIC}, (counts, sent)
    assert counts.get("/nav/corrected") == sent["ins"] and counts.get("/nav/odometry") == sent["ins"], (counts, sent)
    # issue 23: one corrected fix and one transform (tf_rate_hz 0) per INS too
    assert counts.get("/nav/fix") == sent["ins"] and counts.get("/tf") == sent["ins"], (counts, sent)
    # each topic in its publisher's order: a sample repaired after a lost datagram (its reception
    # stamp later than the next one's) must not be put after the next one (seen before the fix)
    assert back == {}, back
    # one error estimate per fused aid sample (GNSS 10 Hz + DISS 10 Hz), but the last horizon's (1 s)
    assert counts.get("/nav/error_estimate", 0) >= sent["gnss"] + sent["diss"] - 2 * 10 * 1.5, counts
    m = re.search(r"shutting down: (\d+) inputs accepted, (\d+) late, (\d+) rejected, (\d+) malformed, (\d+) refused steps", r["node_log"])
    assert m and m.groups()[1:] == ("0", "0", "0", "0"), r["node_log"][-2000:]


@pytest.mark.real_rclpy
@pytest.mark.parametrize("settings", list(NODE_SETTINGS))
def test_node_outputs_replay_bit_for_bit_from_the_recorded_bag(settings, tmp_path):
    """issue 22, item 4: `navc replay --bag` of the recorded inputs (with the node's parameter
    file, if it had one) gives exactly the node's /nav/corrected, /nav/odometry and
    /nav/error_estimate: the same count, every field bit-equal (TOLERANCE), with the node's
    defaults and without the compensation, message by message in order.
    The replay ends as the node ends (`--no-flush`: the last horizon's aids stay unfused)."""
    if not _has_bag_replay():
        pytest.skip(f"`navc replay --bag` missing: {_navc()} replay --help has no --bag (the rosbag2 replay of issue 22 "
                    f"has not landed in this build); the recording itself is checked by test_recorder_loses_nothing_*")
    r = _flight(settings)
    assert r["sim_rc"] == 0 and r["rec_rc"] == 0, (r["sim_log"][-2000:], r["rec_log"])
    params = ["--params", r["params"]] if r["params"] else []
    out = str(tmp_path / "replay")
    t0 = time.monotonic()
    p = subprocess.run([_navc(), "replay", "--bag", r["bag"], "--no-flush", "--out-bag", out, *params], capture_output=True, text=True)
    replay_s = time.monotonic() - t0
    assert p.returncode == 0, p.stderr
    tol = TOLERANCE[settings]
    report = check_replay.compare_bags(r["bag"], out, tol=tol)
    import io
    text = io.StringIO()
    check_replay.print_report(report, text)
    print(f"\n[{settings}] navc replay --bag: {replay_s:.2f} s\n{text.getvalue()}")
    # the user's command agrees (it replays on its own and compares the same way)
    tol_args = ["--tolerance", repr(tol)] if tol is not None else []
    sh = subprocess.run([CHECK_SH, r["bag"], "--navc", _navc(), *tol_args, *params], capture_output=True, text=True,
                        env={**os.environ, "NAVC_JAZZY_VENV": os.path.dirname(os.path.dirname(sys.executable))})
    assert sh.returncode == (0 if report["ok"] else 1), (sh.returncode, sh.stdout, sh.stderr)
    assert sorted(report["topics"]) == sorted(COMPARED[settings]), report["topics"].keys()
    for t, tr in report["topics"].items():
        assert tr["in_replay"], f"{t} absent from the replay"
        assert tr["recorded"] == tr["replayed"], f"{t}: recorded {tr['recorded']}, replayed {tr['replayed']}\n{text.getvalue()}"
    assert report["ok"], text.getvalue()


# ------------------------------------------------------------------------------------------------
# check_replay.py without DDS: tiny bags written with rosbags

def _corrected(ts, i: int, vy: float):
    T = ts.types
    stamp = T["builtin_interfaces/msg/Time"](sec=i, nanosec=10_000_000 * i)
    return T["nav_correction_msgs/msg/CorrectedNavigation"](
        header=T["std_msgs/msg/Header"](stamp=stamp, frame_id="map"), mode="gnss_diss", latitude=0.97 + i * 1e-7, longitude=0.65,
        altitude=6000.0, velocity=T["geometry_msgs/msg/Vector3"](x=0.5, y=vy, z=0.0), roll=1e-6, pitch=-2e-6, yaw=1.5708,
        velocity_covariance=np.array([2.5e-5, 0.0, 0.0, 2.3e-5 + i], dtype=np.float64))


def _write_bag(path: str, msgs, single_file: bool = False) -> str:
    """A rosbag2 MCAP bag (version 9) of (topic, type, message) written with rosbags; returns the
    directory, or its .mcap with single_file."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    ts = bag_record.typestore()
    conns = {}
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        for i, (topic, ty, m) in enumerate(msgs):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, ty, typestore=ts,
                                                offered_qos_profiles=[bag_record.rosbags_qos(1, 10, 1, 2)])
            w.write(conns[topic], 1_000_000_000 + i * 1_000_000, ts.serialize_cdr(m, ty))
    if single_file:
        (mcap,) = [f for f in os.listdir(path) if f.endswith(".mcap")]
        return os.path.join(path, mcap)
    return path


def _run_check(*args):
    return subprocess.run([sys.executable, CHECK_PY, *args], capture_output=True, text=True)


CN = "nav_correction_msgs/msg/CorrectedNavigation"


def test_check_replay_passes_identical_bags_and_names_a_one_ulp_field_and_its_message(tmp_path):
    """issue 22: check_replay.py --compare is bit-exact: identical bags exit 0; one float one
    ulp off (message #2's velocity.y) exits 1, naming the field, its message index and the
    values; a --tolerance above the ulp lets it through."""
    ts = bag_record.typestore()
    ys = [219.25, 219.5, 219.75]
    a = _write_bag(str(tmp_path / "a"), [("/nav/corrected", CN, _corrected(ts, i, y)) for i, y in enumerate(ys)])
    same = _write_bag(str(tmp_path / "same"), [("/nav/corrected", CN, _corrected(ts, i, y)) for i, y in enumerate(ys)],
                      single_file=True)
    off = list(ys)
    off[2] = math.nextafter(off[2], math.inf)
    b = _write_bag(str(tmp_path / "b"), [("/nav/corrected", CN, _corrected(ts, i, y)) for i, y in enumerate(off)])

    p = _run_check("--compare", a, same)
    assert p.returncode == 0, (p.stdout, p.stderr)
    assert "/nav/corrected: recorded 3, replayed 3" in p.stdout and "identical" in p.stdout, p.stdout

    js = str(tmp_path / "r.json")
    p = _run_check("--compare", a, b, "--json", js)
    assert p.returncode == 1, (p.stdout, p.stderr)
    assert "velocity.y: largest |diff| 2.84217e-14, 1 ulp in 1 messages; first at #2" in p.stdout, p.stdout
    assert "first differing message: #2" in p.stdout, p.stdout
    with open(js) as f:
        rep = json.load(f)
    fields = rep["topics"]["/nav/corrected"]["fields"]
    assert list(fields) == ["velocity.y"], fields
    assert fields["velocity.y"]["first_index"] == 2 and fields["velocity.y"]["max_ulps"] == 1
    assert fields["velocity.y"]["first"] == [219.75, off[2]]

    assert _run_check("--compare", a, b, "--tolerance", "1e-13").returncode == 0
    assert _run_check("--compare", a, b, "--tolerance", "1e-14").returncode == 1


def test_check_replay_reads_a_bag_written_by_another_writer_with_its_own_definitions(tmp_path):
    """issue 22: nothing only bag_record.py writes is needed: a bare .mcap from Foxglove's
    mcap-ros2 writer (schema = the concatenated .msg text, as `ros2 bag record` embeds it; no
    metadata.yaml, no QoS) compares bit-identical to the same messages written with rosbags."""
    from mcap_ros2.writer import Writer as McapWriter
    ts = bag_record.typestore()
    ys = [219.25, 219.5, 219.75]
    ours = _write_bag(str(tmp_path / "ours"), [("/nav/corrected", CN, _corrected(ts, i, y)) for i, y in enumerate(ys)])
    msgdef, _ = ts.generate_msgdef(CN, ros_version=2)
    foreign = str(tmp_path / "foreign.mcap")
    with open(foreign, "wb") as f:
        w = McapWriter(f)
        schema = w.register_msgdef(CN, msgdef)
        for i, y in enumerate(ys):
            m = _corrected(ts, i, y)
            w.write_message("/nav/corrected", schema, {
                "header": {"stamp": {"sec": m.header.stamp.sec, "nanosec": m.header.stamp.nanosec}, "frame_id": "map"},
                "mode": m.mode, "latitude": m.latitude, "longitude": m.longitude, "altitude": m.altitude,
                "velocity": {"x": m.velocity.x, "y": m.velocity.y, "z": m.velocity.z}, "roll": m.roll, "pitch": m.pitch, "yaw": m.yaw,
                "velocity_covariance": [float(c) for c in m.velocity_covariance]},
                log_time=1_000_000_000 + i, publish_time=1_000_000_000 + i, sequence=i)
        w.finish()
    p = _run_check("--compare", foreign, ours)
    assert p.returncode == 0 and "/nav/corrected: recorded 3, replayed 3" in p.stdout, (p.stdout, p.stderr)


def test_check_replay_counts_a_missing_message_as_a_difference(tmp_path):
    """issue 22: a replay with one message fewer is not identical, even where the common
    messages agree."""
    ts = bag_record.typestore()
    a = _write_bag(str(tmp_path / "a"), [("/nav/corrected", CN, _corrected(ts, i, 1.0)) for i in range(3)])
    b = _write_bag(str(tmp_path / "b"), [("/nav/corrected", CN, _corrected(ts, i, 1.0)) for i in range(2)])
    p = _run_check("--compare", a, b)
    assert p.returncode == 1 and "recorded 3, replayed 2" in p.stdout and "counts differ by -1" in p.stdout, p.stdout


def test_check_replay_refuses_a_missing_bag_or_one_without_outputs_in_one_line(tmp_path):
    """issue 22: bad input is one clear line on stderr and exit code 2, never a traceback."""
    ts = bag_record.typestore()
    T = ts.types
    ins_only = _write_bag(str(tmp_path / "inputs"), [("/gyro/precession_angles", "nav_correction_msgs/msg/PrecessionAngles",
                                                     T["nav_correction_msgs/msg/PrecessionAngles"](
                                                         header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=1, nanosec=0),
                                                                                         frame_id="base_link"),
                                                         delta=0.0, lambda_angle=0.0, theta=0.0))])
    not_a_bag = tmp_path / "junk"
    not_a_bag.mkdir()
    (not_a_bag / "metadata.yaml").write_text("this: is not rosbag2\n")
    cases = {
        "missing": [str(tmp_path / "nope")],
        "no outputs": [ins_only],
        "no outputs (compare)": ["--compare", ins_only, ins_only],
        "not a bag": ["--compare", str(not_a_bag), str(not_a_bag)],
        "bad tolerance": ["--compare", ins_only, ins_only, "--tolerance", "-1"],
    }
    for what, args in cases.items():
        for cmd in ([sys.executable, CHECK_PY, *args], [CHECK_SH, *args]):
            p = subprocess.run(cmd, capture_output=True, text=True,
                               env={**os.environ, "NAVC_JAZZY_VENV": os.path.dirname(os.path.dirname(sys.executable))})
            lines = p.stderr.strip().splitlines()
            assert p.returncode == 2 and len(lines) == 1 and lines[0].startswith("check_replay: "), (what, cmd[0], p.returncode, p.stderr)
            assert "Traceback" not in p.stderr and p.stdout == "", (what, p.stdout)
