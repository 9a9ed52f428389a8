"""nav_correction_node and platform_sim over real DDS, fed and watched from Python (issue 4).

Each test runs in its own network namespace with only `lo` up (`run_in_netns`), so it is hermetic and
cannot see other DDS processes. Inputs come from the simulator library (`navc simulate`) played at
rate by Python publishers; accuracy is judged against the simulator's truth.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import tempfile
import time

import pytest

import navros
from navros.hermetic import run_in_netns
import judges
import nodekit as nk

pytestmark = pytest.mark.real_rclpy

# the scenario with a visible INS error: initial velocity error and misalignment
BIG_ERRORS = nk.BIG_ERRORS


def _truth_and_ins(records):
    return judges.truth_and_ins(records, digits=6, axes=3)


def _start_node(extra=(), env=None):
    return nk.NodeProcess("nav_correction_node", ["-p", "diagnostics_period_s:=0.5", *extra], env=env)


# ------------------------------------------------------------------------------------------------
@nk.reaped
def _outputs_case():
    records = nk.read_log(nk.simulate(40.0, BIG_ERRORS))
    truth, ins = _truth_and_ins(records)
    node_proc = _start_node()
    navros.init()
    try:
        node = navros.create_node("probe")
        col = nk.Collector(node, {**nk.OUTPUTS, "/rosout": "rcl_interfaces/msg/Log"})
        player = nk.Player(node)
        assert player.wait_matched(node), "node's subscriptions never matched:\n" + node_proc.output()
        navros.spin_until(node, lambda: all(p.get_publisher_count() > 0 for p in col.subs), 10.0)
        t0 = time.monotonic()
        player.play(node, records, rate_factor=4.0)
        play_wall = time.monotonic() - t0
        navros.spin_until(node, lambda: col.count("/nav/corrected") >= player.sent["ins"], 5.0)
        nk.wait_fresh_diagnostics(node, col, 3.0)
        assert node_proc.alive(), node_proc.output()
        stop_s = node_proc.stop()
    finally:
        navros.shutdown()
    cor = col.msgs["/nav/corrected"]
    odo = col.msgs["/nav/odometry"]
    est = col.msgs["/nav/error_estimate"]
    raw_rms, cor_rms, n = nk.horizontal_errors(cor, ins, truth, settle_s=10.0)
    last_est = est[-1][1]
    diag = col.last("/diagnostics")
    ins_diag = nk.diag_values(diag, "input /ins/solution")
    filt = nk.diag_values(diag, "filter")
    stamps = [nk.stamp_of(m) for _, m in cor]
    rate = (len(cor) - 1) / (cor[-1][0] - cor[0][0])
    return dict(sent=player.sent, n_cor=len(cor), n_odo=len(odo), n_est=len(est), raw=raw_rms, cor=cor_rms, n=n,
                frames=(cor[0][1].header.frame_id, odo[0][1].header.frame_id, odo[0][1].child_frame_id),
                mode=cor[-1][1].mode, est_names=list(last_est.state_names), est_estimator=last_est.estimator,
                est_len=(len(last_est.values), len(last_est.std_devs), len(last_est.innovations)), nis=last_est.nis,
                monotonic=all(b > a for a, b in zip(stamps, stamps[1:])), ins_stamps=sorted(ins)[:3], first_stamps=stamps[:3],
                rate=rate, play_wall=play_wall, ins_diag=ins_diag, filt=filt, stop_s=stop_s,
                quat=tuple(float(getattr(odo[-1][1].pose.pose.orientation, k)) for k in "xyzw"),
                cov=[float(c) for c in cor[-1][1].velocity_covariance],
                rosout=[(m.name, m.msg) for _, m in col.msgs["/rosout"]])


def test_node_outputs_types_frames_stamps_rates_and_beats_raw_ins():
    r = run_in_netns(_outputs_case, timeout_s=120)
    # every INS message produced one corrected navigation and one odometry, stamped with its stamp
    assert r["n_cor"] == r["sent"]["ins"] and r["n_odo"] == r["sent"]["ins"], r
    assert r["first_stamps"] == pytest.approx(r["ins_stamps"], abs=1e-6)
    assert r["monotonic"]
    # 40 s of log at 4× real time: the INS rate (100 Hz) × 4
    assert 300 < r["rate"] < 480, r["rate"]
    assert r["frames"] == ("map", "map", "base_link")
    assert r["mode"] == "gnss_diss"
    assert abs(sum(c * c for c in r["quat"]) - 1) < 1e-9
    assert r["cov"][0] > 0 and r["cov"][3] > 0
    # one error estimate per aiding update (GNSS 10 Hz + DISS 10 Hz)
    assert r["n_est"] >= 0.95 * (r["sent"]["gnss_velocity"] + r["sent"]["diss"]), r
    assert r["est_names"] == ["dvx", "dvy", "alpha", "beta", "psi", "ex", "ey", "ez", "dlat", "dlon", "diss_k"]
    assert r["est_len"] == (11, 11, 2) and r["est_estimator"] == "kalman" and math.isfinite(r["nis"])
    # diagnostics count what came in; nothing was refused
    assert int(r["ins_diag"]["received"]) == r["sent"]["ins"]
    assert r["ins_diag"]["malformed"] == "0" and r["ins_diag"]["rejected"] == "0"
    assert r["filt"]["estimator"] == "kalman" and r["filt"]["refused_steps"] == "0"
    # the point of it all: corrected beats raw INS against truth
    print(f"\nhorizontal velocity RMS after 10 s: raw INS {r['raw']:.4f} m/s, corrected {r['cor']:.4f} m/s over {r['n']} samples")
    assert r["n"] > 200
    assert r["cor"] < 0.1 and r["cor"] < 0.25 * r["raw"], r
    assert r["stop_s"] < 1.0, f"SIGINT exit took {r['stop_s']:.3f} s"
    # logs reach /rosout too, under the node's name
    assert any(n == "nav_correction_node" and "mode → gnss" in m for n, m in r["rosout"]), r["rosout"][:5]


# ------------------------------------------------------------------------------------------------
@nk.reaped
def _switch_case():
    records = nk.read_log(nk.simulate(30.0, BIG_ERRORS))
    node_proc = _start_node()
    navros.init()
    try:
        node = navros.create_node("probe")
        col = nk.Collector(node, {"/nav/error_estimate": nk.OUTPUTS["/nav/error_estimate"],
                                  "/nav_correction_node/parameter_result": "std_msgs/msg/String",
                                  "/diagnostics": nk.OUTPUTS["/diagnostics"]})
        String = navros.get_message("std_msgs/msg/String")
        req = node.create_publisher(String, "/nav_correction_node/parameter_request", qos_depth=10)
        player = nk.Player(node)
        assert player.wait_matched(node) and col.matched(node), node_proc.output()
        navros.spin_until(node, lambda: req.get_subscription_count() > 0, 10.0)
        results = col.msgs["/nav_correction_node/parameter_result"]
        steps = [("filter.estimator: jazwinski\nfilter.jazwinski.window: 20", 10.0),
                 ("{filter: {estimator: nonsense}}", 15.0),
                 ("qos_depth: 3", 18.0),
                 ("filter.estimator: bank", 21.0)]
        marks = []
        t_prev = 0.0
        for text, t_at in steps:
            player.play(node, records, rate_factor=5.0, t_from=t_prev, t_to=t_at)
            n_before = len(results)
            req.publish(String(data=text))
            assert navros.spin_until(node, lambda: len(results) > n_before, 5.0), f"no parameter_result for {text!r}"
            marks.append((t_at, results[-1][1].data))
            t_prev = t_at
        player.play(node, records, rate_factor=5.0, t_from=t_prev)
        navros.spin_until(node, lambda: False, 1.2)
        alive = node_proc.alive()
        node_proc.stop()
    finally:
        navros.shutdown()
    by_time = [(nk.stamp_of(m), m.estimator) for _, m in col.msgs["/nav/error_estimate"]]
    filt = nk.diag_values(col.last("/diagnostics"), "filter")
    return dict(marks=marks, by_time=by_time, alive=alive, filt=filt)


def test_estimator_switch_while_running_shows_in_error_estimate():
    r = run_in_netns(_switch_case, timeout_s=120)
    (t1, ok1), (_, bad), (_, restart), (t3, ok3) = r["marks"]
    assert ok1.startswith("ok:") and "jazwinski" in ok1, ok1
    assert bad.startswith("error:") and "filter.estimator" in bad, bad
    assert restart.startswith("error:") and "qos_depth" in restart, restart
    assert ok3.startswith("ok:") and "bank" in ok3, ok3
    est = r["by_time"]

    def names(lo, hi):
        return {e for t, e in est if lo <= t < hi}

    # the estimator runs at the fusion horizon (1 s behind the newest INS), and the request's flight
    # time blurs the edges by well under 1 s more
    assert names(0, t1 - 2) == {"kalman"}
    assert names(t1 + 1, t3 - 2) == {"jazwinski"}, "the refused requests must not change the estimator"
    assert names(t3 + 1, 1e9) == {"bank"}
    assert r["alive"] and r["filt"]["estimator"] == "bank"


# ------------------------------------------------------------------------------------------------
@nk.reaped
def _remap_params_case(params_file):
    records = nk.read_log(nk.simulate(12.0, BIG_ERRORS))
    node_proc = nk.NodeProcess("nav_correction_node", ["--params-file", params_file, "-r", "/ins/solution:=/aircraft/ins",
                                                       "-r", "__node:=navc2", "-r", "__ns:=/fleet", "-r", "/nav/corrected:=corrected"])
    navros.init()
    try:
        node = navros.create_node("probe")
        col = nk.Collector(node, {"/fleet/corrected": nk.OUTPUTS["/nav/corrected"], "/nav/error_estimate": nk.OUTPUTS["/nav/error_estimate"],
                                  "/diagnostics": nk.OUTPUTS["/diagnostics"]})
        player = nk.Player(node, prefix="/aircraft")
        player.pub["ins"] = node.create_publisher("nav_correction_msgs/msg/InsSolution", "/aircraft/ins", qos_depth=400)
        assert player.wait_matched(node), node_proc.output()
        # our subscriptions too: a corrected message the node writes before they match is gone
        assert col.matched(node), node_proc.output()
        player.play(node, records, rate_factor=4.0)
        navros.spin_until(node, lambda: col.count("/fleet/corrected") >= player.sent["ins"], 5.0)
        n_diag = col.count("/diagnostics")
        navros.spin_until(node, lambda: col.count("/diagnostics") > n_diag, 3.0)
        node_proc.stop()
    finally:
        navros.shutdown()
    diag = col.last("/diagnostics")
    return dict(sent=player.sent["ins"], n_cor=col.count("/fleet/corrected"), est=col.last("/nav/error_estimate").estimator,
                names=[s.name for s in diag.status], log=node_proc.output())


def test_remaps_node_name_namespace_and_parameter_file():
    # qos_depth 400 (and the player's 400): a second of the 4x flight's 400 Hz on every reliable
    # keep-last channel. 20 (50 ms) lost 371 of 1200 outputs once on a loaded CI machine (issue 21):
    # KEEP_LAST drops what a late reader has not taken, which is DDS, not the remaps under test.
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as f:
        f.write("/**:\n  ros__parameters:\n    qos_depth: 400\n/fleet/navc2:\n  ros__parameters:\n    diagnostics_period_s: 0.5\n"
                "    filter:\n      estimator: bank\nnav_correction_node:\n  ros__parameters:\n    filter:\n      estimator: jazwinski\n")
    r = run_in_netns(_remap_params_case, f.name, timeout_s=90)
    assert r["n_cor"] == r["sent"] > 0, r
    assert r["est"] == "bank", "the section for /fleet/navc2 applies, the one for /nav_correction_node does not"
    assert "navc2: input /aircraft/ins" in r["names"], r["names"]
    assert "/aircraft/ins reliable/volatile/keep_last(400) + companion best_effort/volatile/keep_last(400)" in r["log"] and "/fleet/navc2 up" in r["log"]


@pytest.mark.parametrize("args, key", [
    (["-p", "filter.estimator:=best"], "filter.estimator"),
    (["-p", "filter.max_latency_s:=-1"], "filter.max_latency_s"),
    (["-p", "qos_depth:=0"], "qos_depth"),
    (["-p", "no_such_key:=1"], "no_such_key"),
    (["--params-file", "/nonexistent.yaml"], "/nonexistent.yaml"),
    (["--bogus"], "--bogus"),
])
def test_bad_parameters_exit_2_naming_the_key(args, key):
    p = subprocess.run([nk.binary("nav_correction_node"), "--ros-args", *args], capture_output=True, text=True, timeout=20)
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert key in p.stderr, p.stderr


# ------------------------------------------------------------------------------------------------
WRONG_TYPE = "geometry_msgs/msg/TwistStamped"   # what the test publishes on /ins/solution beside the InsSolution


def _wrong_type_publisher():
    """Real rclpy: a publisher of another type on /ins/solution (its own context: a participant
    holds one type per topic name). The closest a real rclpy peer gets to bad bytes on the topic:
    rclpy cannot write undecodable ones, and Fast DDS matches endpoints by type name."""
    w = nk.ForeignPublisher(WRONG_TYPE, "/ins/solution", depth=10, name="wrong_type")
    m = w.msg_type()
    m.header = nk.header(12.007, "map")
    m.twist.linear = nk.vec3([1.0, 2.0, 3.0])
    return w, m


@nk.reaped
def _bad_input_case():
    records = nk.read_log(nk.simulate(40.0, BIG_ERRORS))
    truth, ins = _truth_and_ins(records)
    node_proc = _start_node()
    navros.init()
    extra = {}
    try:
        node = navros.create_node("probe")
        col = nk.Collector(node, nk.OUTPUTS)
        player = nk.Player(node)
        assert player.wait_matched(node), node_proc.output()
        bad, bad_msg = _wrong_type_publisher()
        # Fast DDS never matches a reader of another type, so give discovery as long as it ever
        # took (2.7 s) and record what it saw
        navros.spin_until(node, lambda: False, 3.0)
        extra["wrong_type_matched"] = bad.get_subscription_count()
        extra["graph_types"] = sorted({ty for i in node.get_publishers_info_by_topic("/ins/solution") for ty in [i.topic_type]})
        player.play(node, records, rate_factor=5.0, t_to=12.0)
        ins_recs = [r for r in records if r["kind"] == "ins"]
        gnss_recs = [r for r in records if r["kind"] == "gnss_velocity"]
        # a NaN-valued INS; GNSS with an infinite velocity and one with a negative covariance
        nan_ins = dict(ins_recs[1250]); nan_ins["vel_enu_mps"] = [float("nan"), 1.0, 0.0]; nan_ins["t_s"] = 12.005
        player.pub["ins"].publish(nk.ins_msg(nan_ins))
        nan_gnss = dict(gnss_recs[120]); nan_gnss["vel_enu_mps"] = [float("inf"), 0.0, 0.0]; nan_gnss["stamp_s"] = 12.006
        player.pub["gnss_velocity"].publish(nk.gnss_msg(nan_gnss))
        neg_gnss = dict(gnss_recs[120]); neg_gnss["covariance_m2ps2"] = [-0.01, 0.0, 0.0, 0.0, -0.01, 0.0, 0.0, 0.0, 0.01]
        neg_gnss["stamp_s"] = 12.0065
        player.pub["gnss_velocity"].publish(nk.gnss_msg(neg_gnss))
        # out of order: a GNSS sample 5 s in the past (beyond the 1 s fusion horizon)
        player.pub["gnss_velocity"].publish(nk.gnss_msg(gnss_recs[70]))
        # another type on the topic name
        for _ in range(3):
            bad.publish(bad_msg)
        navros.spin_until(node, lambda: False, 0.3)
        player.play(node, records, rate_factor=5.0, t_from=12.0, t_to=20.0)
        extra["ins_diag_20s"] = nk.diag_values(col.last("/diagnostics"), "input /ins/solution")
        # the GNSS publisher dies (its participant goes away) and a new one returns 3 s of log later
        navros.shutdown()
        navros.init()
        node = navros.create_node("probe2")
        col2 = nk.Collector(node, nk.OUTPUTS)
        player2 = nk.Player(node)
        assert player2.wait_matched(node), node_proc.output()
        player2.play(node, records, rate_factor=5.0, t_from=23.0)
        navros.spin_until(node, lambda: False, 0.3)
        nk.wait_fresh_diagnostics(node, col2, 3.0)
        alive = node_proc.alive()
        stop_s = node_proc.stop()
    finally:
        navros.shutdown()
    raw_rms, cor_rms, n = nk.horizontal_errors(col2.msgs["/nav/corrected"], ins, truth, settle_s=25.0)
    diag = col2.last("/diagnostics")
    vals = [v for _, m in col.msgs["/nav/corrected"] + col2.msgs["/nav/corrected"] for v in (m.velocity.x, m.velocity.y)]
    return dict(alive=alive, stop_s=stop_s, raw=raw_rms, cor=cor_rms, n=n, all_finite=all(math.isfinite(v) for v in vals),
                ins=nk.diag_values(diag, "input /ins/solution"), gnss=nk.diag_values(diag, "input /gnss/velocity"),
                filt=nk.diag_values(diag, "filter"), log=node_proc.output(), **extra)


def test_malformed_nan_out_of_order_and_a_dying_publisher_do_no_harm():
    """A publisher of another type (TwistStamped) on /ins/solution, which Fast DDS does not match
    with the node's InsSolution reader: nothing of it reaches the node. (Undecodable bytes on the
    topic — which real rclpy cannot write — are the Cyclone interop suite's:
    test_cyclone_interop.py::test_undecodable_ins_samples_are_counted_as_malformed.)"""
    r = run_in_netns(_bad_input_case, timeout_s=150)
    assert r["alive"], r["log"]
    print(f"\nwrong type on /ins/solution from real rclpy: its publisher matched {r['wrong_type_matched']} subscriptions; "
          f"the rclpy graph shows publishers of {r['graph_types']}; node's input /ins/solution diagnostics at t = 20 s: "
          f"{r['ins_diag_20s']}; at the end: {r['ins']}")
    assert r["wrong_type_matched"] == 0, r["wrong_type_matched"]
    assert WRONG_TYPE in r["graph_types"] and "nav_correction_msgs/msg/InsSolution" in r["graph_types"], r["graph_types"]
    assert r["ins"]["malformed"] == "0", r["ins"]
    assert "could not decode" not in r["log"]
    assert int(r["ins"]["rejected"]) == 1 and int(r["gnss"]["rejected"]) == 2, (r["ins"], r["gnss"])
    assert int(r["gnss"]["late"]) >= 1, r["gnss"]
    assert r["filt"]["refused_steps"] == "0"
    assert "rejected a message" in r["log"] and "older than the fusion horizon" in r["log"]
    # the estimate is unharmed: no NaN ever went out and the corrected velocity still beats raw INS
    assert r["all_finite"]
    print(f"\nafter the bad inputs and the publisher's return: raw INS {r['raw']:.4f} m/s, corrected {r['cor']:.4f} m/s")
    assert r["n"] > 100 and r["cor"] < 0.1 and r["cor"] < 0.25 * r["raw"], r
    assert r["stop_s"] < 1.0


# ------------------------------------------------------------------------------------------------
@nk.reaped
def _sigterm_case():
    node_proc = _start_node()
    navros.init()
    try:
        node = navros.create_node("probe")
        col = nk.Collector(node, {"/diagnostics": nk.OUTPUTS["/diagnostics"]})
        assert navros.spin_until(node, lambda: col.count("/diagnostics") > 0, 10.0), node_proc.output()
        import signal
        stop_s = node_proc.stop(signal.SIGTERM)
        rc = node_proc.proc.returncode
    finally:
        navros.shutdown()
    return dict(stop_s=stop_s, rc=rc, stale=nk.level_of(col.last("/diagnostics").status[0]))


def test_sigterm_exits_cleanly_within_1s_and_reports_stale_inputs():
    r = run_in_netns(_sigterm_case, timeout_s=60)
    assert r["rc"] == 0 and r["stop_s"] < 1.0, r
    assert r["stale"] == 3  # DiagnosticStatus.STALE: no INS message yet


# ------------------------------------------------------------------------------------------------
@nk.reaped
def _end_to_end_case(duration_s, rate_factor):
    desc = {"launch": [
        {"node": {"executable": nk.binary("nav_correction_node"), "name": "nav_correction_node",
                  "parameters": [os.path.join(nk.ROOT, "config", "demo.yaml")]}},
        {"node": {"executable": nk.binary("platform_sim"), "name": "platform_sim",
                  # the judge's truth subscription too: volatile, so a late match loses the start
                  "parameters": [os.path.join(nk.ROOT, "config", "demo.yaml"), {"duration_s": duration_s, "rate_factor": rate_factor,
                                                                                 "wait_for_topics": ["/ins/solution", "/sim/truth"]}]}},
    ]}
    navros.init()
    logf = tempfile.NamedTemporaryFile("w+", suffix=".launch.log", delete=False)
    h = None
    try:
        node = navros.create_node("judge")
        # The judge reads the error estimate (20 Hz) against the truth (10 Hz), not the 2 kHz
        # corrected stream: corrected − truth = (INS − x̂) − truth = e_true − x̂ exactly, and a Python
        # subscriber at 2 kHz would take the CPU the two nodes need on this 2-core machine.
        # (test_node_outputs_* checks one /nav/corrected per INS message.)
        col = nk.Collector(node, {"/nav/error_estimate": nk.OUTPUTS["/nav/error_estimate"], "/sim/truth": "nav_correction_msgs/msg/SimTruth",
                                  "/diagnostics": nk.OUTPUTS["/diagnostics"]}, depth=1000)
        est_sub, _, diag_sub = col.subs
        h = nk.launch_staged(desc, node, [est_sub, diag_sub], out=logf)
        t0 = time.monotonic()
        sim_done = lambda: h.returncodes.get("platform_sim") is not None
        navros.spin_until(node, sim_done, duration_s / rate_factor + 30.0)
        wall = time.monotonic() - t0
        n_diag = col.count("/diagnostics")
        navros.spin_until(node, lambda: col.count("/diagnostics") > n_diag, 3.0)
        rc = h.stop()
    finally:
        if h is not None and h.running():
            h.stop()
        navros.shutdown()
    logf.seek(0)
    truth = {round(nk.stamp_of(m), 4): (m.errors[0], m.errors[1]) for _, m in col.msgs["/sim/truth"]}
    assert list(col.msgs["/sim/truth"][0][1].error_names[:2]) == ["dvx", "dvy"]
    raw = cor = 0.0
    n = 0
    for _, e in col.msgs["/nav/error_estimate"]:
        t = round(nk.stamp_of(e), 4)
        if t < 60.0 or t not in truth:
            continue
        ex, ey = truth[t]
        raw += ex ** 2 + ey ** 2
        cor += (ex - e.values[0]) ** 2 + (ey - e.values[1]) ** 2
        n += 1
    diag = col.last("/diagnostics")
    return dict(raw=math.sqrt(raw / (2 * n)) if n else float("nan"), cor=math.sqrt(cor / (2 * n)) if n else float("nan"), n=n, wall=wall,
                rc=rc, codes=h.returncodes, n_truth=len(truth), truth_gaps=nk.gaps(truth, 0.1, 0.1, duration_s), diag_stamp=nk.stamp_of(diag) if diag else None,
                ins=nk.diag_values(diag, "input /ins/solution") if diag else None,
                filt=nk.diag_values(diag, "filter") if diag else None, log=logf.read())


def test_platform_sim_and_node_end_to_end_on_manoeuvres_at_20x():
    duration_s, rate_factor = 400.0, 20.0
    r = run_in_netns(_end_to_end_case, duration_s, rate_factor, timeout_s=180)
    print(f"\nmanoeuvres {duration_s:.0f} s at {rate_factor:.0f}×: {r['wall']:.1f} s wall; horizontal velocity RMS after 60 s: "
          f"raw INS {r['raw']:.4f} m/s, corrected {r['cor']:.4f} m/s over {r['n']} samples; late {r['filt'] and r['filt']['late']}")
    assert r["codes"].get("platform_sim") == 0, r["log"][-3000:]
    # every INS message reached the node (100 Hz × 400 s); truth at 10 Hz; almost nothing late
    assert int(r["ins"]["received"]) == duration_s * 100, r["ins"]
    assert r["n_truth"] >= 0.999 * duration_s * 10, (r["n_truth"], "missing truth stamps (first, last, count):", r["truth_gaps"])
    assert int(r["filt"]["late"]) <= 0.001 * duration_s * 120, r["filt"]
    # it really ran at the rate factor (20×: 20 s for 400 s, plus start-up)
    assert r["wall"] < duration_s / rate_factor * 1.5 + 5, r["wall"]
    # the node followed /clock: its diagnostics are stamped in sim time
    assert r["diag_stamp"] is not None and 0 < r["diag_stamp"] <= duration_s + 60
    # both aids at 10 Hz, each update matched to a truth sample
    assert r["n"] > 0.9 * (duration_s - 60) * 10, r["n"]
    assert r["cor"] < 0.1 and r["cor"] < 0.5 * r["raw"], r
    assert "mode → gnss_diss" in r["log"]


# ------------------------------------------------------------------------------------------------
@nk.reaped
def _lossless_case(duration_s, rate_factor):
    """platform_sim → nav_correction_node → this process's subscriber (the test's backend), every
    /nav/corrected kept: the node and the judge's subscriptions are matched before the sim
    starts, and the sim waits for the node's INS subscription (wait_for_subscriber_s)."""
    demo = os.path.join(nk.ROOT, "config", "demo.yaml")
    node_proc = nk.NodeProcess("nav_correction_node", ["--params-file", demo])
    navros.init()
    sim = None
    try:
        judge = navros.create_node("judge")
        col = nk.Collector(judge, {"/nav/corrected": nk.OUTPUTS["/nav/corrected"], "/sim/truth": "nav_correction_msgs/msg/SimTruth"},
                           depth=1000)
        cor_sub, truth_sub = col.subs
        t0 = time.monotonic()
        assert navros.spin_until(judge, lambda: cor_sub.get_publisher_count() > 0, 20.0), node_proc.output()
        matched_node_s = time.monotonic() - t0
        sim = nk.NodeProcess("platform_sim", ["--params-file", demo, "-p", f"duration_s:={duration_s}", "-p", f"rate_factor:={rate_factor}",
                                              "-p", "wait_for_subscriber_s:=15.0", "-p", "wait_for_topics:=[/ins/solution, /sim/truth]"])
        t1 = time.monotonic()
        assert navros.spin_until(judge, lambda: truth_sub.get_publisher_count() > 0, 20.0), sim.output()
        matched_sim_s = time.monotonic() - t1
        navros.spin_until(judge, lambda: not sim.alive(), duration_s / rate_factor + 30.0)
        wall = time.monotonic() - t1
        m = re.search(r"sent ins (\d+)", sim.output())
        n_ins = int(m.group(1)) if m else -1
        cor = col.msgs["/nav/corrected"]
        navros.spin_until(judge, lambda: len(cor) >= n_ins, 5.0)
        navros.spin_until(judge, lambda: False, 0.2)     # anything beyond the last (there should be nothing)
        alive = node_proc.alive()
        node_proc.stop()
    finally:
        if sim is not None and sim.alive():
            sim.stop()
        navros.shutdown()
    stamps = [(m.header.stamp.sec, m.header.stamp.nanosec) for _, m in cor]
    truth = {round(nk.stamp_of(m), 4): (m.velocity.x, m.velocity.y, m.errors[0], m.errors[1]) for _, m in col.msgs["/sim/truth"]}
    rows = [(round(nk.stamp_of(m), 4), m.velocity.x, m.velocity.y) for _, m in cor]
    return dict(n_ins=n_ins, stamps=stamps, rows=rows, truth=truth, wall=wall, alive=alive, sim_rc=sim.proc.returncode,
                sim_log=sim.output()[-3000:], log=node_proc.output()[-3000:], matched_node_s=matched_node_s, matched_sim_s=matched_sim_s)


def test_platform_sim_node_subscriber_lossless_at_100hz_ins_with_error_against_truth():
    """Every INS the simulator sent (100 Hz of sim time, played at 4×: 400 Hz) comes back as one
    /nav/corrected, in order, stamped on the INS grid; the corrected velocity against
    /sim/truth beats the raw INS."""
    duration_s, rate_factor, settle_s = 40.0, 4.0, 10.0
    r = run_in_netns(_lossless_case, duration_s, rate_factor, timeout_s=120)
    assert r["sim_rc"] == 0 and r["alive"], (r["sim_log"], r["log"])
    n = r["n_ins"]
    assert n == round(duration_s * 100), (n, r["sim_log"])
    stamps = r["stamps"]
    # lossless and in sequence: the i-th corrected message carries the i-th INS stamp (10 ms grid)
    expected = [(k // 100, (k % 100) * 10_000_000) for k in range(1, n + 1)]
    first_bad = next((i for i, (a, b) in enumerate(zip(stamps, expected)) if a != b), None)
    assert len(stamps) == n and first_bad is None, (len(stamps), n, first_bad, stamps[first_bad:first_bad + 3] if first_bad is not None else None,
                                                    expected[first_bad:first_bad + 3] if first_bad is not None else None)
    # the corrected velocity against the simulator's truth (10 Hz) after settling
    raw = cor = 0.0
    m = 0
    for t, vx, vy in r["rows"]:
        if t < settle_s or t not in r["truth"]:
            continue
        tvx, tvy, ex, ey = r["truth"][t]
        raw += ex * ex + ey * ey
        cor += (vx - tvx) ** 2 + (vy - tvy) ** 2
        m += 1
    raw, cor = math.sqrt(raw / (2 * m)), math.sqrt(cor / (2 * m))
    print(f"\n[rclpy] platform_sim → node → subscriber, {duration_s:.0f} s at {rate_factor:.0f}× ({r['wall']:.1f} s wall): "
          f"{len(stamps)}/{n} /nav/corrected, in order; horizontal velocity RMS after {settle_s:.0f} s against /sim/truth over {m} "
          f"samples: raw INS {raw:.4f} m/s, corrected {cor:.4f} m/s; discovery: judge↔node {r['matched_node_s']:.2f} s, "
          f"judge↔sim {r['matched_sim_s']:.2f} s")
    assert m >= 0.99 * (duration_s - settle_s) * 10, m
    assert cor < 0.05 and cor < 0.25 * raw, (cor, raw)


# ------------------------------------------------------------------------------------------------
@nk.reaped
def _late_judge_case(judge_delay_s):
    """platform_sim with wait_for_topics [/ins/solution, /sim/truth] and the node; the judge's
    truth subscription is made `judge_delay_s` (wall) after both started, as a slow Fast DDS
    discovery makes it late."""
    demo = os.path.join(nk.ROOT, "config", "demo.yaml")
    node_proc = nk.NodeProcess("nav_correction_node", ["--params-file", demo])
    sim = nk.NodeProcess("platform_sim", ["--params-file", demo, "-p", "duration_s:=20.0", "-p", "rate_factor:=10.0",
                                          "-p", "wait_for_subscriber_s:=15.0", "-p", "wait_for_topics:=[/ins/solution, /sim/truth]"])
    navros.init()
    try:
        judge = navros.create_node("judge")
        time.sleep(judge_delay_s)   # the fault under test: a subscriber that comes late on purpose
        col = nk.Collector(judge, {"/sim/truth": "nav_correction_msgs/msg/SimTruth"}, depth=1000)
        navros.spin_until(judge, lambda: not sim.alive(), 30.0)
        navros.spin_until(judge, lambda: False, 0.2)
        node_proc.stop()
    finally:
        if sim.alive():
            sim.stop()
        navros.shutdown()
    truth = [round(nk.stamp_of(m), 4) for _, m in col.msgs["/sim/truth"]]
    return dict(truth=truth, rc=sim.proc.returncode, log=sim.output()[-2000:])


def test_platform_sim_waits_for_a_late_truth_subscriber_so_it_sees_the_whole_flight():
    """The simulator waits for every topic in wait_for_topics, the truth topic among them, so a
    judge whose /sim/truth subscription matches after the node's INS subscription still sees every
    truth sample from the first (0.1 s); otherwise it would miss the flight's start."""
    r = run_in_netns(_late_judge_case, 1.5, timeout_s=60)
    assert r["rc"] == 0, r["log"]
    t = r["truth"]
    assert t and t[0] == 0.1, (t[:3], r["log"])
    assert nk.gaps(t, 0.1, 0.1, 20.0) == [], nk.gaps(t, 0.1, 0.1, 20.0)
    assert "/ins/solution, /sim/truth each have a subscriber; playing" in r["log"], r["log"]


# ------------------------------------------------------------------------------------------------
ECHO_TOPICS = ["/nav/corrected", "/nav/odometry", "/nav/error_estimate", "/diagnostics", "/sim/truth", "/ins/solution",
               "/gnss/velocity", "/doppler/velocity", "/gyro/precession_angles", "/gnss/fix", "/clock"]


ECHO_TYPES = nk.ALL_TOPICS


@nk.reaped
def _echo_case_rclpy():
    """Real rclpy: what `ros2 topic echo --once` / `hz` / `list -t` do, through rclpy itself (the
    CLI's own tests are test_cli.py; ros2cli has no wheel): one subscription per topic takes its first message
    (printed as the echo would), /nav/corrected's arrival rate over 3 s, the ROS graph's topic
    names and types."""
    from navros import msgutil as msgs
    from navros.launch import launch
    demo = os.path.join(nk.ROOT, "config", "demo.yaml")
    desc = {"launch": [
        {"node": {"executable": nk.binary("nav_correction_node"), "name": "nav_correction_node", "parameters": [demo]}},
        {"node": {"executable": nk.binary("platform_sim"), "name": "platform_sim",
                  "parameters": [demo, {"duration_s": 120.0, "rate_factor": 5.0, "wait_for_subscriber_s": 10.0}]}},
    ]}
    navros.init()
    logf = tempfile.NamedTemporaryFile("w+", suffix=".launch.log", delete=False)
    h = None
    try:
        node = navros.create_node("echo")
        first = {}
        stamps = []
        sim_t = [0.0]
        # as the CLI's echoes, which start while the sim runs: take each topic's first message
        # from 5 s of sim time on (/clock), not the start-up ones (ins_only until the first aid)
        START_S = 5.0

        seen = {t: 0 for t in ECHO_TOPICS}     # messages per topic, to tell a stalled stream from a late one

        def cb(topic):
            def f(m):
                seen[topic] += 1
                if topic == "/clock":
                    sim_t[0] = m.clock.sec + m.clock.nanosec * 1e-9
                # not setdefault: its argument, a YAML dump, would then be made for every message, and
                # a judge that spends ~1 ms on each of ~2500/s falls behind, its readers overflow, and
                # `hz` measured the backlog's gaps (350-496 Hz for 500; 5 of 20 runs under 400)
                if sim_t[0] >= START_S and topic not in first:
                    first[topic] = msgs.message_to_yaml(m) + "---\n"
                if topic == "/nav/corrected" and hz_window[0] <= time.monotonic() < hz_window[1]:
                    stamps.append(time.monotonic())
            return f

        hz_window = [float("inf"), float("inf")]
        subs = {t: node.create_subscription(ECHO_TYPES[t], t, cb(t), qos_depth=100) for t in ECHO_TOPICS}
        h = launch(desc, shutdown_timeout=3.0, out=logf)
        ok = navros.spin_until(node, lambda: len(first) == len(ECHO_TOPICS), 30.0)
        why = "" if ok else (f"no message within 30 s from sim time {START_S} s on (now {sim_t[0]:.2f} s); messages so far "
                             f"{seen}; publishers matched {({t: s.get_publisher_count() for t, s in subs.items()})}")
        out = {t: (0 if t in first else 1, first.get(t, ""), why) for t in ECHO_TOPICS}
        # the echoes are done (as the CLI's exit): `hz` listens to /nav/corrected alone
        for t, sub in subs.items():
            if t != "/nav/corrected":
                node.destroy_subscription(sub)
        t0 = time.monotonic()
        hz_window[:] = [t0, t0 + 3.0]
        navros.spin_until(node, lambda: time.monotonic() >= hz_window[1], 5.0)
        rate = (len(stamps) - 1) / (stamps[-1] - stamps[0]) if len(stamps) > 1 else 0.0
        listing = "\n".join(f"{name} [{', '.join(types)}]" for name, types in sorted(node.get_topic_names_and_types())) + "\n"
    finally:
        if h is not None:
            h.stop()
        navros.shutdown()
    return dict(out=out, hz=f"average rate: {rate:.3f}\n", listing=listing)


def _echo_case():
    return _echo_case_rclpy()


def test_topic_echo_hz_and_list_of_every_node_topic():
    r = run_in_netns(_echo_case, timeout_s=120)
    for t in ECHO_TOPICS:
        rc, o, e = r["out"][t]
        assert rc == 0 and o.rstrip().endswith("---"), f"{t}: rc {rc}\n{o}\n{e}"
        if t != "/clock":
            assert "header:\n  stamp:\n    sec: " in o, f"{t}:\n{o}"
    assert "mode: gnss" in r["out"]["/nav/corrected"][1]
    assert "state_names:\n- dvx\n- dvy" in r["out"]["/nav/error_estimate"][1]
    assert "child_frame_id: base_link" in r["out"]["/nav/odometry"][1]
    # 100 Hz INS at 5× real time → 500 Hz of corrected navigation
    rates = [float(l.split(":")[1]) for l in r["hz"].splitlines() if l.startswith("average rate:")]
    assert rates and 400 < rates[-1] < 600, r["hz"]
    for line in ["/nav/corrected [nav_correction_msgs/msg/CorrectedNavigation]", "/nav/odometry [nav_msgs/msg/Odometry]",
                 "/diagnostics [diagnostic_msgs/msg/DiagnosticArray]", "/sim/truth [nav_correction_msgs/msg/SimTruth]",
                 "/clock [rosgraph_msgs/msg/Clock]"]:
        assert line in r["listing"], r["listing"]


# ------------------------------------------------------------------------------------------------
def _add_dummy_interface():
    """A second interface with an address and the default route, IPv6 off (no kernel chatter), so
    anything the processes send off loopback lands in its TX counter. A veth pair whose both ends
    stay in this private namespace (the kernel here has no `dummy` driver): nothing can leave it."""
    for cmd in (["ip", "link", "add", "navc0", "type", "veth", "peer", "name", "navc1"],
                ["sh", "-c", "echo 1 > /proc/sys/net/ipv6/conf/navc0/disable_ipv6; echo 1 > /proc/sys/net/ipv6/conf/navc1/disable_ipv6"],
                ["ip", "addr", "add", "10.213.0.1/24", "dev", "navc0"],
                ["ip", "link", "set", "navc1", "up"],
                ["ip", "link", "set", "navc0", "up", "multicast", "on"],
                ["ip", "route", "add", "default", "dev", "navc0"],
                ["ip", "route", "add", "224.0.0.0/4", "dev", "navc0"]):
        subprocess.run(cmd, check=True, capture_output=True)


def _tx_packets(dev="navc0") -> int:
    # /proc/net/dev is per network namespace (/sys/class/net would show the host's)
    with open("/proc/net/dev") as f:
        for line in f:
            name, _, rest = line.partition(":")
            if name.strip() == dev:
                return int(rest.split()[9])  # receive: 8 fields, then transmit bytes, packets
    raise KeyError(dev)


@nk.reaped
def _loopback_case():
    import socket
    _add_dummy_interface()
    before = _tx_packets()
    node_proc = nk.NodeProcess("nav_correction_node", [])
    navros.init()
    try:
        node = navros.create_node("probe")
        col = nk.Collector(node, {"/nav/corrected": nk.OUTPUTS["/nav/corrected"]})
        # the flight lasts 2 s of wall time: the probe matches the node before it starts (issue 19:
        # a probe that came up after a flight under two pytest workers saw none of it)
        assert col.matched(node), "the probe never matched the node's /nav/corrected"
        sim = nk.NodeProcess("platform_sim", ["-p", "duration_s:=20.0", "-p", "rate_factor:=10.0", "-p", "wait_for_subscriber_s:=5.0"])
        navros.spin_until(node, lambda: sim.proc.poll() is not None, 30.0)
        node_proc.stop()
    finally:
        navros.shutdown()
    tx = _tx_packets() - before
    # control, with no DDS involved: one datagram to the veth's subnet is counted (it stays in
    # this private namespace: the other end is navc1, here too)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as so:
        so.sendto(b"control", ("10.213.0.2", 9))
    control = _tx_packets() - before - tx
    return dict(tx=tx, control=control, n_cor=col.count("/nav/corrected"), sim_rc=sim.proc.returncode, log=node_proc.output())


def test_nothing_leaves_loopback_even_with_another_interface_up():
    r = run_in_netns(_loopback_case, timeout_s=90)
    assert r["sim_rc"] == 0 and r["n_cor"] > 1000, r
    assert r["control"] >= 1, "the TX counter missed a datagram sent through navc0: the check would see nothing"
    assert r["tx"] == 0, f"{r['tx']} packets left through navc0 with default settings"
    assert "discovery Localhost" in r["log"]


# ------------------------------------------------------------------------------------------------
@nk.reaped
def _time_jump_case():
    records = nk.read_log(nk.simulate(25.0, BIG_ERRORS))
    truth, ins = _truth_and_ins(records)
    node_proc = _start_node()
    navros.init()
    try:
        node = navros.create_node("probe")
        col = nk.Collector(node, nk.OUTPUTS)
        player = nk.Player(node)
        assert player.wait_matched(node) and col.matched(node), node_proc.output()
        player.play(node, records, rate_factor=5.0, t_to=15.0)
        n_first = col.count("/nav/corrected")
        # the source restarts: the same flight again from its beginning
        player.play(node, records, rate_factor=5.0)
        navros.spin_until(node, lambda: False, 0.3)
        nk.wait_fresh_diagnostics(node, col, 3.0)
        node_proc.stop()
    finally:
        navros.shutdown()
    second = col.msgs["/nav/corrected"][n_first:]
    raw, cor, n = nk.horizontal_errors(second, ins, truth, settle_s=10.0)
    return dict(filt=nk.diag_values(col.last("/diagnostics"), "filter"), raw=raw, cor=cor, n=n, log=node_proc.output(),
                n_second=len(second), sent=player.sent["ins"])


def test_a_source_restarting_from_time_zero_restarts_the_estimator():
    r = run_in_netns(_time_jump_case, timeout_s=90)
    assert r["filt"]["resets"] == "1", r["filt"]
    assert "INS time base changed" in r["log"], r["log"][-2000:]
    # after the restart it corrects again, as the first time
    assert r["n"] > 100 and r["cor"] < 0.1 and r["cor"] < 0.25 * r["raw"], r


# ------------------------------------------------------------------------------------------------
@nk.reaped
def _domain_case():
    node_proc = nk.NodeProcess("nav_correction_node", ["-p", "diagnostics_period_s:=0.2"], env={"ROS_DOMAIN_ID": "7"})
    seen = {}
    for domain in (0, 7):
        navros.init(domain_id=domain)
        try:
            node = navros.create_node("probe")
            col = nk.Collector(node, {"/diagnostics": nk.OUTPUTS["/diagnostics"]})
            navros.spin_until(node, lambda: col.count("/diagnostics") > 0, 4.0)
            seen[domain] = col.count("/diagnostics")
        finally:
            navros.shutdown()
    node_proc.stop()
    return dict(seen=seen, log=node_proc.output())


def test_ros_domain_id_is_honoured():
    r = run_in_netns(_domain_case, timeout_s=60)
    assert "domain 7" in r["log"], r["log"]
    assert r["seen"][0] == 0 and r["seen"][7] > 0, r["seen"]


# ------------------------------------------------------------------------------------------------
@nk.reaped
def _live_degree_case(duration_s, rate_factor):
    demo = os.path.join(nk.ROOT, "config", "demo.yaml")
    desc = {"launch": [
        {"node": {"executable": nk.binary("nav_correction_node"), "name": "nav_correction_node",
                  "parameters": [demo, {"filter": {"diss": {"enabled": False}}}]}},
        {"node": {"executable": nk.binary("platform_sim"), "name": "platform_sim",
                  "parameters": [demo, {"duration_s": duration_s, "rate_factor": rate_factor}]}},
    ]}
    navros.init()
    h = None
    logf = tempfile.NamedTemporaryFile("w+", suffix=".launch.log", delete=False)
    try:
        node = navros.create_node("judge")
        col = nk.Collector(node, {"/nav/error_estimate": nk.OUTPUTS["/nav/error_estimate"]}, depth=1000)
        h = nk.launch_staged(desc, node, col.subs, out=logf)
        navros.spin_until(node, lambda: h.returncodes.get("platform_sim") is not None, duration_s / rate_factor + 30.0)
        navros.spin_until(node, lambda: False, 0.5)
        h.stop()
    finally:
        if h is not None and h.running():
            h.stop()
        navros.shutdown()
    est = [(nk.stamp_of(m), list(m.observability), list(m.frozen)) for _, m in col.msgs["/nav/error_estimate"]]
    names = list(col.msgs["/nav/error_estimate"][-1][1].state_names)
    return dict(est=est, names=names)


def test_published_azimuth_degree_rises_in_turns_and_falls_in_level_flight():
    r = run_in_netns(_live_degree_case, 900.0, 30.0, timeout_s=150)
    psi = r["names"].index("psi")

    def mean(t0, t1):
        v = [d[psi] for t, d, _ in r["est"] if t0 <= t < t1]
        assert v, (t0, t1)
        return sum(v) / len(v)

    assert all(len(d) == 11 and len(f) == 11 and not any(f) for _, d, f in r["est"])
    level, turn, after = mean(300, 600), mean(630, 720), mean(840, 900)
    print(f"\n/nav/error_estimate ψ degree: level {level:.3f}, turn {turn:.3f}, after {after:.3f}")
    assert level < 0.05 and turn > 0.9 and after < 0.1, (level, turn, after)


# ------------------------------------------------------------------------------------------------
@nk.reaped
def _fix_case():
    demo = os.path.join(nk.ROOT, "config", "demo.yaml")
    desc = {"launch": [
        {"node": {"executable": nk.binary("nav_correction_node"), "name": "nav_correction_node",
                  "parameters": [demo, {"filter": {"gnss_fix": {"enabled": True}}, "diagnostics_period_s": 0.25}]}},
        {"node": {"executable": nk.binary("platform_sim"), "name": "platform_sim", "parameters": [demo, {"duration_s": 120.0}]}},
    ]}
    navros.init()
    h = None
    logf = tempfile.NamedTemporaryFile("w+", suffix=".launch.log", delete=False)
    try:
        node = navros.create_node("judge")
        col = nk.Collector(node, {"/nav/error_estimate": nk.OUTPUTS["/nav/error_estimate"], "/diagnostics": nk.OUTPUTS["/diagnostics"]},
                           depth=1000)
        h = nk.launch_staged(desc, node, col.subs, out=logf)
        navros.spin_until(node, lambda: h.returncodes.get("platform_sim") is not None, 60.0)
        navros.spin_until(node, lambda: False, 0.3)
        h.stop()
    finally:
        if h is not None and h.running():
            h.stop()
        navros.shutdown()
    sources = [m.source for _, m in col.msgs["/nav/error_estimate"]]
    # the last report from while the fixes still came in (the sim's clock freezes at the end)
    fix_diag = [nk.diag_values(m, "input /gnss/fix") for _, m in col.msgs["/diagnostics"]]
    return dict(n_fix=sources.count("gnss_fix"), fix_diag=fix_diag[-1] if fix_diag else None)


def test_gnss_fixes_are_fused_when_configured():
    r = run_in_netns(_fix_case, timeout_s=90)
    # 1 Hz fixes over 120 s
    assert r["n_fix"] >= 110, r
    assert r["fix_diag"] is not None and int(r["fix_diag"]["received"]) >= 110 and r["fix_diag"]["rejected"] == "0", r
