"""rosbag2 MCAP bags both ways against implementations this project did not write (issue 22,
item 3). No DDS: files and subprocesses only.

1. A bag written by `rosbags` (its MCAP writer, its CDR serialiser, rosbags message objects) from a
   simulated flight replays through `navc replay --bag` exactly as its JSONL twin — the same log
   with every stamp replaced by the float the Rust reader computes from the bag's Time and every
   other field by the value the bag decodes to — replays through `navc replay --log`: the output
   JSON Lines are byte-identical. Also under a `--topic` remap, and with unrelated topics in the
   bag (counted and listed on stderr, not an error).
2. The bags navc writes (`replay --out-bag`, `simulate --bag`) decoded by rosbags (our typestore)
   and by Foxglove's mcap + mcap-ros2-support (the schemas embedded in the bag): every field of
   every message equal to the JSONL it came from, converted as src/wire/convert.rs converts it;
   the two decoders agree on every message of every topic; metadata.yaml, QoS, MCAP profile and
   encodings as rosbag2 writes them.

docs/bag_interop.md records the commands, what is compared and the numbers measured.
"""
from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import pytest

import bagkit as bk
from binaries import ROOT, navc_binary

MANOEUVRES = ROOT / "config" / "scenarios" / "manoeuvres.yaml"
# 35° S across the date line (longitudes through ±180°), GNSS out 1200–2100 s (the node goes
# autonomous, then back to GNSS); at 5 Hz truth/INS/precession so it fits the time budget, with the
# precession differentiator's bandwidth lowered to 2 Hz to match (it needs samples at >= 2x it)
DATELINE = ROOT / "config" / "scenarios" / "outage_dateline.yaml"
DATELINE_OPTS = ["-p", "filter.autonomous.formation.bandwidth_hz:=2.0"]
FIX_ON = ["-p", "filter.gnss_fix.enabled:=true"]  # so the NavSatFix degrees → radians path is fused


def run(*args, check=True):
    p = subprocess.run([str(navc_binary()), *map(str, args)], capture_output=True, text=True, timeout=120)
    if check:
        assert p.returncode == 0, f"navc {' '.join(map(str, args))}: exit {p.returncode}\n{p.stderr}"
    return p


def read_log(path: Path):
    lines = path.read_text().splitlines()
    return lines[0], [json.loads(l) for l in lines[1:]]


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    """The two flights as JSON Lines logs (and navc's own bags of them)."""
    d = tmp_path_factory.mktemp("flights")
    out = {}
    for name, scen, dur, extra in (("manoeuvres", MANOEUVRES, 120, []), ("dateline", DATELINE, 2200, ["--rate", 5])):
        log, bag = d / f"{name}.jsonl", d / f"{name}_bag"
        run("simulate", "--scenario", scen, "--duration", dur, *extra, "--out", log, "--bag", bag)
        out[name] = (log, bag)
    return out


# ------------------------------------------------------------------ 1. rosbags-written bag → navc

_CONVERTED: dict[Path, tuple] = {}


def converted(log: Path):
    """`log` as rosbags-serialised messages and its JSONL twin (computed once per log):
    (header line, [(log_time_ns, topic, CDR bytes)], twin text, {what: moved values})."""
    if log in _CONVERTED:
        return _CONVERTED[log]
    ts = bk.typestore()
    conv = bk.LogToBag()
    lines = log.read_text().splitlines()
    items = []
    for line in lines[1:]:
        for topic, msg, log_ns, twin_rec in conv.convert(bk.load_record(line)):
            items.append((log_ns, topic, ts.serialize_cdr(msg, bk.TOPIC_TYPES[topic]),
                          None if twin_rec is None else bk.dump_record(twin_rec)))
    # the bag is read in receive-time order; the log is in the simulator's line order, which is not
    # receive-time order when a release time falls between two truth ticks (the date-line flight at
    # 5 Hz: a GNSS velocity stamped 0.2 s, released at 0.5 s, is written after the INS of 0.6 s).
    # Bag and twin both take receive-time order (a stable sort: ties keep the line order).
    order = sorted(range(len(items)), key=lambda i: items[i][0])
    newest, reordered = 0, 0
    for it in items:  # messages written after one received later than them
        reordered += it[0] < newest
        newest = max(newest, it[0])
    items = [items[i] for i in order]
    twin = [lines[0]] + [it[3] for it in items if it[3] is not None]
    items = [it[:3] for it in items]
    print(f"{log.name}: {reordered} of {len(items)} messages written after one received later")
    for what, moved in conv.moved.items():  # values moved so that a JSONL twin exists (docs/bag_interop.md)
        print(f"{log.name}: {what}: {len(moved)} of {len(items)} messages moved for the twin: {moved[:3]}")
        assert len(moved) <= len(items) // 1000 + 2, f"{what}: {len(moved)} values moved, expected only rare near-misses"
    _CONVERTED[log] = (lines[0], items, "\n".join(twin) + "\n", conv.moved)
    return _CONVERTED[log]


def write_foreign_bag(log: Path, bag: Path, twin: Path, rename: dict[str, str] | None = None,
                      unrelated_every: int = 0) -> dict[str, int]:
    """`log` as a rosbags-written bag at `bag` (MCAP, rosbag2 version 9) and its JSONL twin at
    `twin`; with `unrelated_every`, two topics navc does not know interleaved. Returns the count
    per topic."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = bk.typestore()
    _, items, twin_text, _ = converted(log)
    twin.write_text(twin_text)
    rename = rename or {}
    String, Point = ts.types["std_msgs/msg/String"], ts.types["geometry_msgs/msg/PointStamped"]
    Header, P = ts.types["std_msgs/msg/Header"], ts.types["geometry_msgs/msg/Point"]
    counts: dict[str, int] = {}
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}

        def put(topic, msgtype, data, t_ns):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msgtype, typestore=ts)
            w.write(conns[topic], t_ns, data)
            counts[topic] = counts.get(topic, 0) + 1

        for n, (log_ns, topic, data) in enumerate(items):
            put(rename.get(topic, topic), bk.TOPIC_TYPES[topic], data, log_ns)
            if unrelated_every and n % unrelated_every == 0:
                put("/operator/notes", "std_msgs/msg/String",
                    ts.serialize_cdr(String(data=f"note {n}: ünïcödé"), "std_msgs/msg/String"), log_ns)
            if unrelated_every and n % (3 * unrelated_every) == 1:
                p = Point(header=Header(stamp=bk.time_of_ns(log_ns), frame_id="elsewhere"),
                          point=P(x=1.0 * n, y=-2.0, z=math.pi))
                put("/unrelated/point", "geometry_msgs/msg/PointStamped",
                    ts.serialize_cdr(p, "geometry_msgs/msg/PointStamped"), log_ns)
    return counts


def first_line_difference(a: Path, b: Path) -> str:
    la, lb = a.read_text().splitlines(), b.read_text().splitlines()
    for i, (x, y) in enumerate(zip(la, lb)):
        if x != y:
            d = bk.first_difference(json.loads(x), json.loads(y))
            return f"output line {i + 1} differs at {d}:\n  bag:  {x[:300]}\n  twin: {y[:300]}"
    return f"{len(la)} vs {len(lb)} lines"


def summary(stderr: str, source: Path) -> list[str]:
    """The replay summary (stderr) without the bag's topic listing, the source path neutral."""
    return [l.replace(str(source), "SRC") for l in stderr.splitlines() if not l.startswith("  topic ")]


def replay_both(tmp: Path, bag: Path, twin: Path, opts: list, bag_opts: list = ()):
    out_bag, out_twin = tmp / "from_bag.jsonl", tmp / "from_twin.jsonl"
    pb = run("replay", "--bag", bag, *bag_opts, *opts, "--out", out_bag)
    pt = run("replay", "--log", twin, *opts, "--out", out_twin)
    assert out_bag.stat().st_size > 0
    assert out_bag.read_bytes() == out_twin.read_bytes(), first_line_difference(out_bag, out_twin)
    assert summary(pb.stderr, bag) == summary(pt.stderr, twin)
    return out_bag, pb


@pytest.mark.parametrize("flight,opts", [("manoeuvres", FIX_ON), ("dateline", DATELINE_OPTS)])
def test_rosbags_written_bag_replays_byte_identical_to_its_jsonl_twin(flights, tmp_path, flight, opts):
    log, _ = flights[flight]
    bag, twin = tmp_path / "foreign", tmp_path / "twin.jsonl"
    counts = write_foreign_bag(log, bag, twin)
    out, _ = replay_both(tmp_path, bag, twin, opts)
    kinds = [json.loads(l)["kind"] for l in out.read_text().splitlines()]
    assert kinds.count("corrected") == counts["/ins/solution"]
    if flight == "manoeuvres":
        assert any(k == "estimate" and json.loads(l)["source"] == "gnss_fix"
                   for k, l in zip(kinds, out.read_text().splitlines())), "the fix was not fused"
    else:
        modes = [json.loads(l)["mode"] for l in out.read_text().splitlines() if '"kind":"mode"' in l]
        assert "autonomous" in modes, "the outage did not reach autonomous mode"


def test_rosbags_written_bag_under_a_remapped_ins_topic_replays_with_topic_remap(flights, tmp_path):
    log, _ = flights["manoeuvres"]
    bag, twin = tmp_path / "remapped", tmp_path / "twin.jsonl"
    write_foreign_bag(log, bag, twin, rename={"/ins/solution": "/my_ins/solution"})
    _, pb = replay_both(tmp_path, bag, twin, [], ["--topic", "/ins/solution=/my_ins/solution"])
    assert any(l.split()[1:2] == ["/my_ins/solution"] and l.rstrip().endswith("read") for l in pb.stderr.splitlines()), pb.stderr
    # without the remap the INS topic is not read, and navc says so
    p = run("replay", "--bag", bag, "--out", tmp_path / "unmapped.jsonl")
    assert "the bag has no `/ins/solution`" in p.stderr
    assert not any('"kind":"corrected"' in l for l in (tmp_path / "unmapped.jsonl").read_text().splitlines())


def test_unrelated_topics_in_a_rosbags_bag_are_counted_and_listed_not_an_error(flights, tmp_path):
    log, _ = flights["manoeuvres"]
    bag, twin = tmp_path / "extra", tmp_path / "twin.jsonl"
    counts = write_foreign_bag(log, bag, twin, unrelated_every=97)
    assert counts["/operator/notes"] > 100 and counts["/unrelated/point"] > 30
    _, pb = replay_both(tmp_path, bag, twin, FIX_ON)
    listed = {l.split()[1]: l.split() for l in pb.stderr.splitlines() if l.startswith("  topic ")}
    assert set(listed) == set(counts), pb.stderr
    for topic, n in counts.items():
        f = listed[topic]  # topic NAME TYPE N messages read|not used
        assert f[2] == (bk.TOPIC_TYPES.get(topic) or {"/operator/notes": "std_msgs/msg/String",
                                                     "/unrelated/point": "geometry_msgs/msg/PointStamped"}[topic])
        assert int(f[3]) == n, f
        assert (" ".join(f[5:]) == "not used") == (topic in ("/operator/notes", "/unrelated/point")), f


# ------------------------------------------------------------------ 2. navc-written bags → rosbags, mcap

def nan(v):
    return math.nan if v is None else v


def stamp(t_s):
    ns = bk.ns_of(t_s)
    return {"sec": ns // 10**9, "nanosec": ns % 10**9}


def corrected_expected(o, frame="map"):
    """src/wire/convert.rs corrected_msg."""
    s = o["vel_std_mps"]
    return {"header": {"stamp": stamp(o["t_s"]), "frame_id": frame}, "mode": o["mode"],
            "latitude": o["lat_rad"], "longitude": o["lon_rad"], "altitude": o["alt_m"],
            "velocity": dict(zip("xyz", o["vel_enu_mps"])), "roll": o["roll_rad"], "pitch": o["pitch_rad"],
            "yaw": o["yaw_rad"], "velocity_covariance": [s[0] * s[0], 0.0, 0.0, s[1] * s[1]]}


def estimate_expected(e, frame="map"):
    """src/wire/convert.rs estimate_msg (JSON null = NaN: serde_json writes NaN and None as null)."""
    r = e["report"]
    return {"header": {"stamp": stamp(e["t_s"]), "frame_id": frame}, "estimator": e["estimator"],
            "mode": e["mode"], "source": e["source"], "state_names": e["state_names"],
            "values": [nan(v) for v in e["values"]], "std_devs": [nan(v) for v in e["std"]],
            "innovations": [nan(v) for v in r["innovation"]],
            "innovation_std_devs": [nan(v) for v in r["innovation_std"]], "nis": nan(r["nis"]),
            "accepted": r["fused"], "gated": r["gated"], "q_hat": nan(r["q_hat"]),
            "window": r["window"] or 0, "overload": nan(r["overload"]),
            "observability": [nan(v) for v in (r["observability"] or [])], "frozen": r["frozen"],
            "mode_reason": e["mode_reason"], "mode_time_s": nan(e["mode_time_s"]), "bridging": e["bridging"],
            "bridging_model_age_s": nan(e["bridging_model_age_s"]),
            "bridging_regularity": [nan(v) for v in e["bridging_regularity"]]}


def check_decoders_agree(a: dict, b: dict):
    assert list(a) == list(b), f"topics: rosbags {list(a)} vs mcap {list(b)}"
    for topic in a:
        bk.assert_same_sequence(a[topic], b[topic], f"{topic}: rosbags vs mcap_ros2")


def check_bag_container(bag: Path, want_topics: dict[str, tuple[str, int]], qos_best_effort=("/clock",), depth_of=None):
    """metadata.yaml through rosbags (topics, types, counts, offered QoS); MCAP profile and encodings."""
    from mcap.reader import make_reader
    from rosbags.rosbag2 import Reader

    with Reader(bag) as r:
        got = {t: (i.msgtype, i.msgcount) for t, i in r.topics.items()}
        assert got == want_topics
        assert r.message_count == sum(n for _, n in want_topics.values())
        for c in r.connections:
            (q,) = c.ext.offered_qos_profiles
            rel = "BEST_EFFORT" if c.topic in qos_best_effort else "RELIABLE"
            depth = (depth_of or {}).get(c.topic, 1000)
            assert (q.reliability.name, q.durability.name, q.history.name, q.depth) == (rel, "VOLATILE", "KEEP_LAST", depth), (c.topic, q)
            assert c.ext.serialization_format == "cdr"
    with open(bk.mcap_file(bag), "rb") as f:
        m = make_reader(f)
        assert m.get_header().profile == "ros2"
        s = m.get_summary()
        assert {x.encoding for x in s.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in s.channels.values()} == {"cdr"}
        assert {c.topic: s.schemas[c.schema_id].name for c in s.channels.values()} == {t: v[0] for t, v in want_topics.items()}
        assert {s.channels[k].topic: n for k, n in s.statistics.channel_message_counts.items() if n} == \
            {t: v[1] for t, v in want_topics.items() if v[1]}


@pytest.mark.parametrize("flight,opts", [("manoeuvres", FIX_ON + ["-p", "filter.estimator:=jazwinski"]),
                                         ("dateline", DATELINE_OPTS)])
def test_replay_out_bag_decodes_in_rosbags_and_mcap_ros2_field_for_field(flights, tmp_path, flight, opts):
    log, _ = flights[flight]
    out, bag = tmp_path / "out.jsonl", tmp_path / "out_bag"
    run("replay", "--log", log, *opts, "--out", out, "--out-bag", bag)
    outputs = [json.loads(l) for l in out.read_text().splitlines()]
    rb, mc = bk.decode_rosbags(bag), bk.decode_mcap(bag)
    check_decoders_agree(rb, mc)
    got = {t: [m for _, m in v] for t, v in rb.items()}
    corrected = [corrected_expected(o) for o in outputs if o["kind"] == "corrected"]
    estimates = [estimate_expected(o) for o in outputs if o["kind"] == "estimate"]
    bk.assert_same_sequence(got["/nav/corrected"], corrected, "/nav/corrected")
    bk.assert_same_sequence(got["/nav/error_estimate"], estimates, "/nav/error_estimate")
    # odometry: one per corrected fix, same stamps and frames; the body-frame twist keeps |v|
    odo = got["/nav/odometry"]
    assert len(odo) == len(corrected)
    for i, (o, c) in enumerate(zip(odo, corrected)):
        assert o["header"] == c["header"], i
        assert o["child_frame_id"] == "base_link"
        v, w = o["twist"]["twist"]["linear"], c["velocity"]
        assert math.isclose(math.hypot(v["x"], v["y"], v["z"]), math.hypot(w["x"], w["y"], w["z"]), rel_tol=1e-12, abs_tol=1e-12), i
        q = o["pose"]["pose"]["orientation"]
        assert math.isclose(q["x"] ** 2 + q["y"] ** 2 + q["z"] ** 2 + q["w"] ** 2, 1.0, rel_tol=1e-12), i
    # issue 23: /tf (map → base_link, every sample) is the odometry's pose; /nav/fix the corrected
    # position with the odometry's east/north covariance; across the date line no jump
    tf, fix = got["/tf"], got["/nav/fix"]
    assert len(tf) == len(odo) and len(fix) == len(odo)
    for i, (t, f, o) in enumerate(zip(tf, fix, odo)):
        (x,) = t["transforms"]
        assert (x["header"], x["child_frame_id"]) == (o["header"], "base_link"), i
        p = o["pose"]["pose"]
        assert x["transform"]["translation"] == p["position"] and x["transform"]["rotation"] == p["orientation"], i
        assert f["header"]["stamp"] == o["header"]["stamp"] and f["position_covariance_type"] == 3, i
        c = o["pose"]["covariance"]
        assert list(f["position_covariance"])[:2] == list(c[:2]) and f["position_covariance"][4] == c[7], i
    steps = [math.hypot(b["transforms"][0]["transform"]["translation"]["x"] - a["transforms"][0]["transform"]["translation"]["x"],
                        b["transforms"][0]["transform"]["translation"]["y"] - a["transforms"][0]["transform"]["translation"]["y"])
             for a, b in zip(tf, tf[1:])]
    assert max(steps) < 100.0, max(steps)      # a 20 Hz sample of an aircraft: metres, never the 2πR·cos φ of a wrap
    if flight == "dateline":
        lons = [f["longitude"] for f in fix]
        assert min(lons) < -179.0 and max(lons) > 179.0, (min(lons), max(lons))    # it did cross
    # /rosout: every mode change, in order, as the node words it
    lines = [m["msg"] for m in got["/rosout"]]
    modes = [f"mode → {o['mode']} at t = {o['t_s']:.3f} s: {o['reason']}" for o in outputs if o["kind"] == "mode"]
    assert modes and [l for l in lines if l.startswith("mode → ")] == modes
    assert len(got["/diagnostics"]) >= 0.9 * (outputs[-1]["t_s"] - outputs[0]["t_s"])
    if flight == "manoeuvres":
        assert any(not math.isnan(e["q_hat"]) for e in estimates) and any(e["source"] == "gnss_fix" for e in estimates)
    check_bag_container(bag, {t: (ty, len(got[t])) for t, ty in (
        ("/nav/corrected", "nav_correction_msgs/msg/CorrectedNavigation"), ("/nav/odometry", "nav_msgs/msg/Odometry"),
        ("/nav/error_estimate", "nav_correction_msgs/msg/ErrorEstimate"),
        ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"), ("/rosout", "rcl_interfaces/msg/Log"),
        ("/nav/fix", "sensor_msgs/msg/NavSatFix"), ("/tf", "tf2_msgs/msg/TFMessage"))}, depth_of={"/tf": 100})


def simulated_expected(recs: list[dict]) -> dict[str, list[tuple[int, dict]]]:
    """The simulator's topics from its log, converted as src/wire/convert.rs does (stamps exact ns)."""
    out: dict[str, list] = {}
    v3 = lambda v: dict(zip("xyz", v))  # noqa: E731
    hdr = lambda t, f: {"stamp": stamp(t), "frame_id": f}  # noqa: E731
    for r in recs:
        k = r["kind"]
        if k == "truth":
            nav, e = r["nav"], r["errors"]
            t_ns = bk.ns_of(nav["t_s"])
            out.setdefault("/clock", []).append((t_ns, {"clock": stamp(nav["t_s"])}))
            out.setdefault("/sim/truth", []).append((t_ns, {
                "header": hdr(nav["t_s"], "map"), "latitude": nav["lat_rad"], "longitude": nav["lon_rad"],
                "altitude": nav["alt_m"], "velocity": v3(nav["vel_enu_mps"]), "roll": nav["roll_rad"],
                "pitch": nav["pitch_rad"], "yaw": nav["yaw_rad"], "load_factor": nav["load_factor"],
                "error_names": list(bk.ERROR_NAMES), "errors": e["x"] + e["drift_rps"] + e["accel_error_mps2"]}))
        elif k == "ins":
            out.setdefault("/ins/solution", []).append((bk.ns_of(r["t_s"]), {
                "header": hdr(r["t_s"], "map"), "latitude": r["lat_rad"], "longitude": r["lon_rad"],
                "altitude": r["alt_m"], "velocity": v3(r["vel_enu_mps"]),
                "specific_force": v3(r["specific_force_enu_mps2"]), "roll": r["roll_rad"], "pitch": r["pitch_rad"],
                "yaw": r["yaw_rad"], "platform_rate": v3(r["platform_rate_rps"])}))
        elif k == "precession":
            a = r["angles_rad"]
            out.setdefault("/gyro/precession_angles", []).append((bk.ns_of(r["t_s"]), {
                "header": hdr(r["t_s"], "base_link"), "delta": a[0], "lambda_angle": a[1], "theta": a[2]}))
        elif k == "diss":
            out.setdefault("/doppler/velocity", []).append((bk.ns_of(r["stamp_s"]), {
                "header": hdr(r["stamp_s"], "base_link"), "ground_speed": r["ground_speed_mps"],
                "drift_angle": r["drift_angle_rad"], "ground_speed_variance": r["speed_std_mps"] ** 2,
                "drift_angle_variance": r["drift_angle_std_rad"] ** 2}))
        elif k == "gnss_velocity":
            c, cov = r["covariance_m2ps2"], [0.0] * 36
            for i in range(3):
                cov[i * 6:i * 6 + 3] = c[i * 3:i * 3 + 3]
                cov[(i + 3) * 7] = 1e6
            out.setdefault("/gnss/velocity", []).append((bk.ns_of(r["available_s"]), {
                "header": hdr(r["stamp_s"], "map"), "twist": {"twist": {"linear": v3(r["vel_enu_mps"]),
                                                                          "angular": v3([0.0] * 3)}, "covariance": cov}}))
        elif k == "gnss_fix":
            out.setdefault("/gnss/fix", []).append((bk.ns_of(r["stamp_s"]), {
                "header": hdr(r["stamp_s"], "map"), "status": {"status": 0, "service": 1},
                "latitude": math.degrees(r["lat_rad"]), "longitude": math.degrees(r["lon_rad"]),
                "altitude": r["alt_m"], "position_covariance": r["position_covariance_m2"],
                "position_covariance_type": r["position_covariance_type"]}))
    return out


_DECODED: dict[Path, tuple] = {}


def decoded_simulate_bag(log: Path, bag: Path):
    """(expected from the log, rosbags' decode) of a `navc simulate --bag`, the decoders compared once."""
    if bag not in _DECODED:
        _, recs = read_log(log)
        rb, mc = bk.decode_rosbags(bag), bk.decode_mcap(bag)
        check_decoders_agree(rb, mc)
        _DECODED[bag] = (simulated_expected(recs), rb)
    return _DECODED[bag]


def check_simulate_bag(log: Path, bag: Path, with_log_time: bool):
    want, rb = decoded_simulate_bag(log, bag)
    assert set(rb) == set(want)
    for topic in want:
        bk.assert_same_sequence([m for _, m in rb[topic]], [m for _, m in want[topic]], topic)
        if with_log_time:
            bk.assert_same_sequence([t for t, _ in rb[topic]], [t for t, _ in want[topic]], f"{topic} log_time")
    # every simulator topic is declared, with or without messages (the date-line flight has no DISS or fix)
    check_bag_container(bag, {t: (ty, len(want.get(t, []))) for t, ty in bk.TOPIC_TYPES.items()})


def test_simulate_bag_decodes_in_rosbags_and_mcap_ros2_as_the_log_records(flights):
    """Every message of `navc simulate --bag` equal to its log record converted, its log_time the
    record's release time to the nanosecond; both flights."""
    for log, bag in flights.values():
        check_simulate_bag(log, bag, with_log_time=True)


def test_simulate_bag_log_time_is_the_nearest_nanosecond_of_a_near_tie_release_time(tmp_path):
    """The date-line flight at 10 Hz has release times just below a half nanosecond (t = 1754.2999999995 s
    is 1754299999999.49999... ns): every log_time must still be the nearest nanosecond, the message's
    own stamp (regression, issue 22: `(t*1e9).round()` made it 1 ns more)."""
    log, bag = tmp_path / "d10.jsonl", tmp_path / "d10_bag"
    run("simulate", "--scenario", DATELINE, "--duration", 1760, "--rate", 10, "--out", log, "--bag", bag)
    want = {}
    for r in read_log(log)[1]:
        t = r["nav"]["t_s"] if r["kind"] == "truth" else r.get("available_s", r.get("t_s", r.get("stamp_s")))
        topics = {"truth": ("/clock", "/sim/truth"), "ins": ("/ins/solution",), "precession": ("/gyro/precession_angles",),
                  "diss": ("/doppler/velocity",), "gnss_velocity": ("/gnss/velocity",), "gnss_fix": ("/gnss/fix",)}[r["kind"]]
        for topic in topics:
            want.setdefault(topic, []).append(bk.ns_of(t))
    from rosbags.rosbag2 import Reader
    got: dict[str, list] = {}
    with Reader(bag) as rd:  # log times only: no message decoded
        for conn, t_ns, _ in rd.messages():
            got.setdefault(conn.topic, []).append(t_ns)
    assert set(got) == set(want)
    for topic in want:
        bk.assert_same_sequence(got[topic], want[topic], f"{topic} log_time")


def test_an_lz4_chunked_mcap_from_foxglove_s_writer_replays_as_the_golden_bag_does(tmp_path):
    """The golden bag's messages copied by Foxglove's `mcap` writer into one lz4-chunked `.mcap`
    (no metadata.yaml, another library's summary and indexes) replay to byte-identical outputs
    (issue 22: rosbag2 may record with lz4 as well as zstd)."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer
    golden = ROOT / "tests" / "golden" / "dateline_outage_300s"
    src = next(golden.glob("*.mcap"))
    lz4 = tmp_path / "golden_lz4.mcap"
    with open(src, "rb") as f, open(lz4, "wb") as g:
        r = make_reader(f)
        s = r.get_summary()
        w = Writer(g, compression=CompressionType.LZ4)
        w.start(profile="ros2", library="test_bag_interop lz4 copy")
        sid = {k: w.register_schema(sc.name, sc.encoding, sc.data) for k, sc in s.schemas.items()}
        cid = {k: w.register_channel(c.topic, c.message_encoding, sid[c.schema_id], c.metadata) for k, c in s.channels.items()}
        for _sc, ch, m in r.iter_messages(log_time_order=False):
            w.add_message(cid[ch.id], m.log_time, m.data, m.publish_time, m.sequence)
        w.finish()
    with open(lz4, "rb") as g:
        chunks = make_reader(g).get_summary().chunk_indexes
    assert chunks and {c.compression for c in chunks} == {"lz4"}, "the copy is lz4-chunked"
    a, b = tmp_path / "zstd.jsonl", tmp_path / "lz4.jsonl"
    run("replay", "--bag", golden, "--out", a)
    run("replay", "--bag", lz4, "--out", b)
    assert a.read_bytes() == b.read_bytes() and a.stat().st_size > 1_000_000
