"""Cyclone DDS interop: the node and the simulator against a Cyclone DDS peer — what a ROS 2 Jazzy
user on rmw_cyclonedds_cpp (the second DDS vendor) runs. PyPI has no rmw_cyclonedds wheel, so the
peer is PyPI `cyclonedds` with rmw_cyclonedds_cpp's wire conventions (scripts/navros/cyclone:
`rt/<topic>`, `<pkg>::msg::dds_::<Type>_`, unkeyed, XCDR1; services in its request/reply mapping
with the 16-byte header). Every other test speaks real rclpy (Fast DDS).

- every topic type both ways: a Cyclone peer publishes every sensor input (InsSolution,
  TwistWithCovarianceStamped, DopplerVelocity, PrecessionAngles, NavSatFix), the node decodes and
  fuses each; the node's four outputs and platform_sim's topics (SimTruth, Clock and the sensor
  types it publishes) are decoded by Cyclone subscribers;
- discovery (each side matches the other's endpoints; the node's publications show in Cyclone's
  builtin topics with ROS 2 type names) and a late joiner (a Cyclone participant that subscribes
  after the node is publishing matches and receives);
- undecodable bytes on /ins/solution (only a raw DDS writer can send them) are counted and logged;
- the parameter services in rmw_cyclonedds_cpp's mapping (list/get/describe/set, a refusal,
  /parameter_events), counted by the node as requests its Fast DDS servers could not decode.
"""

from __future__ import annotations

import os
import time

import pytest

import navros
from navros.hermetic import run_in_netns
import faultkit as fk
import judges
import nodekit as nk

pytestmark = pytest.mark.cyclone_interop

INPUT_KINDS = ("ins", "gnss_velocity", "diss", "precession", "gnss_fix")


def _raw_reader(topic: str, type_name: str, depth: int = 1000):
    """A Cyclone DataReader in a participant of its own (another process's, as far as DDS goes)."""
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from navros.cyclone import facade
    from navros.cyclone.msgs import get_message
    dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
    return dp, DataReader(dp, Topic(dp, "rt" + topic, get_message(type_name)), qos=facade.qos(depth))


def _truncated_ins_writer():
    """A writer of the InsSolution type name whose payload is only a header (bytes the node
    cannot decode), in a participant of its own. Returns (participant, writer, a message)."""
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.idl import make_idl_struct
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic
    from navros.cyclone import facade
    Time = navros.get_message("builtin_interfaces/msg/Time")
    Header = navros.get_message("std_msgs/msg/Header")
    Truncated = make_idl_struct("Truncated", "nav_correction_msgs::msg::dds_::InsSolution_", {"header": Header})
    dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
    w = DataWriter(dp, Topic(dp, "rt/ins/solution", Truncated), qos=facade.qos(10))
    return dp, w, Truncated(header=Header(stamp=Time(sec=6, nanosec=7_000_000), frame_id="map"))


@nk.reaped
def _inputs_outputs_case(records):
    assert navros.backend_name() == "cyclonedds"
    node_proc = fk.start_node({"filter": {"gnss_fix": {"enabled": True}}}, diag_period_s=0.25)
    navros.init()
    late_dp = bad_dp = None
    try:
        node = navros.create_node("cyclone_peer")
        col = nk.Collector(node, nk.OUTPUTS)
        player = nk.Player(node, depth=1000, kinds=INPUT_KINDS)
        t0 = time.monotonic()
        assert player.wait_matched(node, col, timeout_s=20.0), "discovery: not every endpoint matched\n" + node_proc.output()
        matched_s = time.monotonic() - t0
        pubs_seen = {t: node.count_publishers(t) for t in nk.OUTPUTS}
        bad_dp, bad, bad_msg = _truncated_ins_writer()
        assert navros.spin_until(node, lambda: len(bad.get_matched_subscriptions()) > 0, 10.0), node_proc.output()
        player.play(node, records, 5.0, t_to=6.0)
        for _ in range(3):
            bad.write(bad_msg)
        # the late joiner: a participant that appears while the node publishes at 500 Hz
        late_dp, late = _raw_reader("/nav/corrected", nk.OUTPUTS["/nav/corrected"])
        t_late = time.monotonic()
        player.play(node, records, 5.0, t_from=6.0)
        late_matched_s = None
        tm = nk.time_msg([r for r in records if r["kind"] == "ins"][-1]["t_s"])
        cor = col.msgs["/nav/corrected"]
        got_last = navros.spin_until(node, lambda: bool(cor) and (cor[-1][1].header.stamp.sec, cor[-1][1].header.stamp.nanosec)
                                     == (tm.sec, tm.nanosec), 5.0)
        nk.wait_fresh_diagnostics(node, col, 3.0)
        late_got = late.take(N=100000)
        if late.get_matched_publications():
            late_matched_s = time.monotonic() - t_late
        alive = node_proc.alive()
        node_proc.stop()
    finally:
        navros.shutdown()
    diag = col.last("/diagnostics")
    est = [m for _, m in col.msgs["/nav/error_estimate"]]
    odo = col.msgs["/nav/odometry"]
    return dict(sent=dict(player.sent), matched_s=matched_s, pubs_seen=pubs_seen, got_last=got_last, alive=alive,
                n_cor=len(cor), n_odo=len(odo), n_est=len(est), sources=sorted({m.source for m in est}),
                odo_frame=odo[-1][1].child_frame_id if odo else None, cor_mode=cor[-1][1].mode if cor else None,
                late=len(late_got), late_first=nk.stamp_of(late_got[0]) if late_got else None, late_matched=late_matched_s is not None,
                inputs={t: nk.diag_values(diag, f"input {t}") for ty, t in (nk.INPUTS[k] for k in INPUT_KINDS)},
                aids={a: nk.diag_values(diag, f"aid {a}") for a in ("gnss_velocity", "diss", "gnss_fix")},
                status=sorted(s.name for s in diag.status), log=node_proc.output())


def test_cyclone_peer_inputs_are_fused_outputs_decoded_late_joiner_and_bad_bytes_counted():
    records = [r for r in fk.flight(12.0, nk.BIG_ERRORS) if r["kind"] in INPUT_KINDS]
    r = run_in_netns(_inputs_outputs_case, records, backend="cyclonedds", timeout_s=90)
    assert r["alive"], r["log"]
    # discovery both ways: every input publisher matched the node's reader, every output reader a node writer
    assert all(n >= 1 for n in r["pubs_seen"].values()), r["pubs_seen"]
    # every input type decoded: received = sent, nothing malformed but the 3 truncated INS
    sent = r["sent"]
    for kind in INPUT_KINDS:
        topic = nk.INPUTS[kind][1]
        d = r["inputs"][topic]
        want = sent[kind] + (3 if kind == "ins" else 0)
        assert int(d["received"]) == want, (topic, d, sent)
        assert int(d["malformed"]) == (3 if kind == "ins" else 0), (topic, d)
    assert "could not decode" in r["log"]
    # and fused: each aid, the precession angles through the INS path (the corrected output of
    # every INS, in every output type)
    for a, d in r["aids"].items():
        assert int(d["fused"]) > 0, (a, d)
    assert r["got_last"] and r["n_cor"] == r["n_odo"] == sent["ins"], (r["n_cor"], r["n_odo"], sent)
    assert r["n_est"] > 0 and {"gnss_velocity", "diss", "gnss_fix"} <= set(r["sources"]), r["sources"]
    assert r["odo_frame"] == "base_link" and r["cor_mode"] == "gnss_diss", (r["odo_frame"], r["cor_mode"])
    assert any(s.endswith("filter") for s in r["status"]), r["status"]
    # the late joiner matched the node's writer and got its samples from then on
    assert r["late_matched"] and r["late"] > 100, (r["late"], r["late_first"])
    print(f"\nCyclone peer: matched in {r['matched_s']:.2f} s; sent {sent}; outputs {r['n_cor']} corrected / {r['n_odo']} odometry / "
          f"{r['n_est']} estimates; late joiner got {r['late']} from t = {r['late_first']:.2f} s")


@nk.reaped
def _sim_case(duration_s):
    topics = {t: ty for t, ty in nk.ALL_TOPICS.items() if t not in nk.OUTPUTS}
    demo = os.path.join(nk.ROOT, "config", "demo.yaml")
    navros.init()
    try:
        node = navros.create_node("cyclone_judge")
        col = nk.Collector(node, topics)
        sim = nk.NodeProcess("platform_sim", ["--params-file", demo, "-p", f"duration_s:={duration_s}", "-p", "rate_factor:=5.0",
                                              "-p", "wait_for_subscriber_s:=15.0", "-p", "wait_for_topics:=[/ins/solution, /sim/truth]"])
        assert col.matched(node, 20.0), sim.output()
        navros.spin_until(node, lambda: sim.proc.poll() is not None, duration_s / 5.0 + 20.0)
        navros.spin_until(node, lambda: False, 0.3)
        rc = sim.proc.poll()
        if rc is None:
            sim.stop()
    finally:
        navros.shutdown()
    ins = col.msgs["/ins/solution"]
    return dict(rc=rc, counts={t: col.count(t) for t in topics}, log=sim.output(),
                ins_vel=(ins[-1][1].velocity.x, ins[-1][1].velocity.y) if ins else None,
                truth_names=list(col.msgs["/sim/truth"][-1][1].error_names[:2]) if col.msgs["/sim/truth"] else None,
                clock=col.msgs["/clock"][-1][1].clock.sec if col.msgs["/clock"] else None)


def test_platform_sim_topics_decode_on_cyclone():
    r = run_in_netns(_sim_case, 10.0, backend="cyclonedds", timeout_s=60)
    assert r["rc"] == 0, r["log"]
    assert all(n > 0 for n in r["counts"].values()), r["counts"]
    assert r["counts"]["/ins/solution"] >= 900, r["counts"]        # 100 Hz × 10 s, lossless from the first
    assert r["truth_names"] == ["dvx", "dvy"] and r["clock"] >= 9, r
    assert 150 < abs(r["ins_vel"][0]) + abs(r["ins_vel"][1]) < 400, r["ins_vel"]


@nk.reaped
def _params_case():
    from navros.cyclone.params import CycloneParameterClient
    from navros.params import event_summary, events
    node_proc = fk.start_node(diag_period_s=0.25)
    navros.init()
    try:
        node = navros.create_node("cyclone_param")
        got_events = []
        events(node, lambda e: got_events.append(event_summary(e)))
        col = nk.Collector(node, {"/diagnostics": nk.OUTPUTS["/diagnostics"]})
        c = CycloneParameterClient(node, "/nav_correction_node", timeout_sec=10.0)
        assert c.wait_for_services(20.0), node_proc.output()
        names, _ = c.list()
        before = c.get(["filter.estimator", "qos_depth", "no.such"])
        desc = c.describe(["qos_depth"])
        set_ok = c.set({"filter.estimator": "jazwinski"})
        refused = c.set({"qos_depth": 5})
        atomic = c.set_atomically({"filter.jazwinski.window": 0})
        after = c.get(["filter.estimator"])
        navros.spin_until(node, lambda: any("filter.estimator" in e["changed"] for e in got_events), 5.0)
        nk.wait_fresh_diagnostics(node, col, 3.0)
        node_proc.stop()
    finally:
        navros.shutdown()
    diag = col.last("/diagnostics")
    params_status = {}
    for s in diag.status:
        for kv in s.values:
            if kv.key.startswith("parameter_requests_not_"):
                params_status[kv.key] = int(kv.value)
    return dict(names=names, before=before, desc=desc, set_ok=set_ok, refused=refused, atomic=atomic, after=after,
                events=[e for e in got_events if e["node"].endswith("nav_correction_node")], counts=params_status,
                log=node_proc.output())


def test_parameter_services_in_rmw_cyclonedds_mapping():
    r = run_in_netns(_params_case, backend="cyclonedds", timeout_s=90)
    assert len(r["names"]) >= 100 and "filter.estimator" in r["names"], r["names"][:10]
    assert r["before"] == ["kalman", 1000, None] or r["before"][0] == "kalman", r["before"]
    assert r["before"][2] is None
    assert r["desc"][0]["read_only"] and r["desc"][0]["description"], r["desc"]
    assert r["set_ok"] == [(True, "")], r["set_ok"]
    assert r["after"] == ["jazwinski"], r["after"]
    ok, why = r["refused"][0]
    assert not ok and "read-only" in why, r["refused"]
    ok, why = r["atomic"]
    assert not ok and "filter.jazwinski.window" in why, r["atomic"]
    assert any(e["changed"].get("filter.estimator") == "jazwinski" for e in r["events"]), r["events"]
    # the Cyclone requests reached the Fast DDS servers too, which could not decode them; the
    # Cyclone servers decoded every one
    assert r["counts"].get("parameter_requests_not_fastrtps", 0) >= 5 and r["counts"].get("parameter_requests_not_cyclonedds") == 0, r["counts"]
