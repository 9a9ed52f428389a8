"""The autonomous mode (issue 10) over real DDS — correction from the gyros' precession angles when
no external velocity is fused, the mode machine around a GNSS outage, and refused precession angles.

Each case runs in its own network namespace with only `lo` up (`run_in_netns`). Cases 1 and 2 run
`platform_sim` and `nav_correction_node` on sim time (config/demo.yaml: use_sim_time, depth 1000)
and judge /nav/corrected against /sim/truth by stamp: SimTruth carries the true velocity and the
true INS error (errors[0:2] = INS − truth), so one subscription gives both the truth and the raw
INS error. They run the simulator at `truth_rate_hz` 20 (INS and precession angles at 20 Hz; the
differentiator needs ≥ 2 × 5 Hz) so the Python judge can take every corrected message at 20×
(400 Hz) next to the two nodes on a 2-core machine; the offline replay gives the same numbers at
100 Hz (autonomous 600 s: corrected 0.095 m/s at 100 Hz, 0.091 m/s at 20 Hz). Case 3 plays a
100 Hz flight from Python (system clock), with faults on /gyro/precession_angles.
"""

from __future__ import annotations

import math
import os
import tempfile
import time

import pytest

import navros
from navros.hermetic import run_in_netns
import faultkit as fk
import nodekit as nk

pytestmark = pytest.mark.real_rclpy

AFTER_S = 2.0          # filter.autonomous.after_s (default)
STALE_S = 0.5          # filter.autonomous.stale_s (default)
MAX_LATENCY_S = 1.0    # filter.max_latency_s (default): the estimator (and the mode) run this far behind the newest INS
SIM_RATE_HZ = 20.0     # platform_sim truth_rate_hz in cases 1 and 2
DEMO = os.path.join(nk.ROOT, "config", "demo.yaml")
SIM_TRUTH = "nav_correction_msgs/msg/SimTruth"


def _key(t: float) -> float:
    return round(t, 4)


def _collapse(seq):
    out = []
    for x in seq:
        if not out or out[-1] != x:
            out.append(x)
    return out


def _sim_node(scenario: str, duration_s: float, rate_factor: float) -> nk.NodeProcess:
    return nk.NodeProcess("platform_sim", ["--params-file", DEMO, "-p", f"scenario:={scenario}", "-p", f"duration_s:={duration_s}",
                                           "-p", f"rate_factor:={rate_factor}", "-p", f"truth_rate_hz:={SIM_RATE_HZ}",
                                           "-p", "truth_decimation:=1", "-p", "wait_for_subscriber_s:=15.0",
                                           "-p", "wait_for_topics:=[/ins/solution, /sim/truth]"])


def _nav_node(extra=()) -> nk.NodeProcess:
    return nk.NodeProcess("nav_correction_node", ["--params-file", DEMO, "-p", "diagnostics_period_s:=0.25", *extra])


def _cor_rows(msgs):
    """(stamp, vx, vy, mode, σe, σn) of every /nav/corrected message, in arrival order."""
    return [(nk.stamp_of(m), m.velocity.x, m.velocity.y, m.mode, math.sqrt(max(m.velocity_covariance[0], 0.0)),
             math.sqrt(max(m.velocity_covariance[3], 0.0))) for _, m in msgs]


def _truth_rows(msgs):
    """{stamp key: (true ve, true vn, raw INS error e, raw INS error n)}"""
    return {_key(nk.stamp_of(m)): (m.velocity.x, m.velocity.y, m.errors[0], m.errors[1]) for _, m in msgs}


def _est_rows(msgs):
    return [dict(t=nk.stamp_of(m), mode=m.mode, source=m.source, accepted=bool(m.accepted), gated=bool(m.gated),
                 reason=m.mode_reason, mode_time=m.mode_time_s, names=list(m.state_names),
                 bridging=m.bridging, bridging_age=m.bridging_model_age_s, bridging_reg=list(m.bridging_regularity)) for _, m in msgs]


@nk.reaped
def _run_sim_and_nodes(scenario: str, duration_s: float, rate_factor: float, extra_nodes=()):
    """Start nav_correction_node (+ `extra_nodes`: (name, ros args, {topic: type}) more), wait until
    the judge's subscriptions matched them, start platform_sim, collect until it has exited and
    the corrected output of its last INS arrived. Returns plain data."""
    node_proc = _nav_node()
    others = [(name, _nav_node(args), topics) for name, args, topics in extra_nodes]
    navros.init()
    try:
        judge = navros.create_node("judge")
        topics = {"/nav/corrected": nk.OUTPUTS["/nav/corrected"], "/nav/error_estimate": nk.OUTPUTS["/nav/error_estimate"],
                  "/diagnostics": nk.OUTPUTS["/diagnostics"], "/sim/truth": SIM_TRUTH,
                  "/gnss/velocity": nk.INPUTS["gnss_velocity"][0]}
        for _, _, t in others:
            topics.update(t)
        col = nk.Collector(judge, topics, depth=1000)
        node_subs = [s for s, t in zip(col.subs, topics) if t not in ("/sim/truth", "/gnss/velocity")]
        assert navros.spin_until(judge, lambda: all(s.get_publisher_count() > 0 for s in node_subs), 20.0), \
            "the node's outputs never matched:\n" + node_proc.output()
        sim = _sim_node(scenario, duration_s, rate_factor)
        truth_sub = col.subs[list(topics).index("/sim/truth")]
        assert navros.spin_until(judge, lambda: truth_sub.get_publisher_count() > 0, 20.0), sim.output()
        t0 = time.monotonic()
        navros.spin_until(judge, lambda: not sim.alive(), duration_s / rate_factor + 40.0)
        wall = time.monotonic() - t0
        n_ins = int(round(duration_s * SIM_RATE_HZ))
        last_stamp = _key(n_ins / SIM_RATE_HZ)
        cor = col.msgs["/nav/corrected"]
        navros.spin_until(judge, lambda: bool(cor) and _key(nk.stamp_of(cor[-1][1])) >= last_stamp, 5.0)
        n_diag = col.count("/diagnostics")
        navros.spin_until(judge, lambda: col.count("/diagnostics") >= n_diag + 2, 3.0)
        alive = node_proc.alive() and all(p.alive() for _, p, _ in others)
        sim_rc = sim.proc.wait(5) if sim.proc.poll() is None else sim.proc.returncode
        node_proc.stop()
        for _, p, _ in others:
            p.stop()
    finally:
        navros.shutdown()
    diags = [fk.diag_summary(m) for _, m in col.msgs["/diagnostics"]]
    res = dict(wall=wall, sim_rc=sim_rc, alive=alive, n_ins_expected=n_ins, cor=_cor_rows(cor), truth=_truth_rows(col.msgs["/sim/truth"]),
               est=_est_rows(col.msgs["/nav/error_estimate"]), diags=diags, log=node_proc.output(), sim_log=sim.output(),
               gnss=[nk.stamp_of(m) for _, m in col.msgs["/gnss/velocity"]])
    for name, p, t in others:
        res[name] = dict(cor=_cor_rows(col.msgs[[k for k in t if k.endswith("corrected")][0]]), log=p.output())
    return res


def _errors(cor, truth, t0=-1.0, t1=1e18):
    """[(t, raw e, raw n, corrected e, corrected n)] by stamp over [t0, t1)."""
    out = []
    for t, vx, vy, *_ in cor:
        k = _key(t)
        if t0 <= t < t1 and k in truth:
            tv = truth[k]
            out.append((t, tv[2], tv[3], vx - tv[0], vy - tv[1]))
    return out


def _rms(errs, raw: bool) -> float:
    if not errs:
        return float("nan")
    i = 1 if raw else 3
    return math.sqrt(sum(e[i] ** 2 + e[i + 1] ** 2 for e in errs) / (2 * len(errs)))


# ------------------------------------------------------------------------------------------------
# 1. platform_sim → node on the autonomous scenario (no GNSS, no DISS)

def test_platform_sim_autonomous_scenario_corrects_from_precession_angles():
    duration_s, rate_factor, settle_s = 600.0, 20.0, 60.0
    r = run_in_netns(_run_sim_and_nodes, "autonomous", duration_s, rate_factor, timeout_s=duration_s / rate_factor + 90)
    assert r["sim_rc"] == 0, r["sim_log"][-3000:]
    assert r["alive"], r["log"][-3000:]
    cor, est, truth = r["cor"], r["est"], r["truth"]
    # every INS message (20 Hz × 600 s) came back corrected
    assert len(cor) >= 0.99 * r["n_ins_expected"], (len(cor), r["n_ins_expected"])

    # the mode machine switched at after_s of sim time (by stamp): the first estimate that says
    # autonomous dates the switch (stamp − mode_time_s)
    auto = [e for e in est if e["mode"] == "autonomous"]
    assert auto, _collapse([e["mode"] for e in est])
    first = auto[0]
    t_switch = first["t"] - first["mode_time"]
    t_label = next(c[0] for c in cor if c[3] == "autonomous")
    print(f"\nautonomous: mode switch at {t_switch:.3f} s (stamp), first /nav/corrected labelled autonomous at {t_label:.3f} s; "
          f"reason {first['reason']!r}")
    assert AFTER_S <= t_switch <= AFTER_S + 1.0, t_switch
    assert t_label <= AFTER_S + MAX_LATENCY_S + 0.5, t_label
    assert "precession" in first["reason"], first["reason"]
    # from then on: autonomous only, every estimate an update from the precession angles
    assert _collapse([c[3] for c in cor]) == ["ins_only", "autonomous"], _collapse([c[3] for c in cor])
    assert all(e["mode"] == "autonomous" and e["source"] == "precession" for e in est if e["t"] > t_switch + 0.5), \
        {(e["mode"], e["source"]) for e in est}
    prec = [e for e in est if e["source"] == "precession"]
    accepted = sum(e["accepted"] for e in prec)
    # one fused sample per fuse_period_s (1 s)
    assert len(prec) >= 0.95 * (duration_s - 5) and accepted >= 0.95 * len(prec), (len(prec), accepted)
    steps = [b["t"] - a["t"] for a, b in zip(prec, prec[1:])]
    assert all(0.9 < s < 1.1 for s in steps), (min(steps), max(steps))
    # the new trailing fields: the reason stays, mode_time_s counts sim time in the mode
    assert all("precession" in e["reason"] for e in prec)
    assert all(abs(e["mode_time"] - (e["t"] - t_switch)) < 1e-3 for e in prec), [(e["t"], e["mode_time"]) for e in prec[:3]]

    # /diagnostics: the filter says autonomous, why and since when; the precession aid fuses
    last = r["diags"][-1]
    lv, msg, vals = last["filter"]
    assert vals["mode"] == "autonomous" and "precession" in vals["mode_reason"], vals
    assert 0.0 <= float(vals["mode_time_s"]) and abs(float(vals["mode_time_s"]) - (float(vals["estimate_time_s"]) - t_switch)) < 1.1, vals
    assert lv == fk.OK, msg
    plv, pmsg, pvals = last["aid precession"]
    assert plv == fk.OK and pmsg.startswith("fusing"), (plv, pmsg)
    # issue 11: the outage forecaster reports itself — on this short flight, no model yet (it needs
    # min_history_s of aided history), in the estimates and in /diagnostics; OK while autonomous
    assert all(e["bridging"].startswith("gmdh: no model yet") and math.isnan(e["bridging_age"]) and len(e["bridging_reg"]) == 2
               and all(math.isnan(x) for x in e["bridging_reg"]) for e in est), est[-1]
    blv, bmsg, bvals = last["bridging"]
    assert blv == fk.OK and bvals["method"] == "gmdh" and bvals["active"] == "false" and bvals["builds"] == "0", (blv, bmsg, bvals)
    # every fused update is published (the seating of the reference on entering the mode is not an update)
    assert int(pvals["fused"]) == accepted, (pvals, accepted)

    # accuracy against truth: corrected vs raw INS over the same stamps after settling
    errs = _errors(cor, truth, settle_s)
    raw, corrected = _rms(errs, True), _rms(errs, False)
    late = _errors(cor, truth, duration_s - 100.0)
    print(f"autonomous {duration_s:.0f} s at {rate_factor:.0f}× ({r['wall']:.1f} s wall): horizontal velocity RMS after {settle_s:.0f} s: "
          f"raw INS {raw:.4f} m/s, corrected {corrected:.4f} m/s (ratio {corrected / raw:.3f}) over {len(errs)} samples; "
          f"last 100 s: raw {_rms(late, True):.4f}, corrected {_rms(late, False):.4f} m/s")
    assert len(errs) > 0.95 * (duration_s - settle_s) * SIM_RATE_HZ, len(errs)
    assert corrected < 0.5 * raw, (corrected, raw)
    assert corrected < 0.15, corrected
    # the raw error keeps growing, the corrected one does not
    assert _rms(late, False) < 0.25 * _rms(late, True), (_rms(late, False), _rms(late, True))


# ------------------------------------------------------------------------------------------------
# 2. a GNSS outage: gnss → autonomous → gnss

OUTAGE = (180.0, 280.0)


def _outage_scenario() -> str:
    import yaml
    with open(os.path.join(nk.ROOT, "config", "scenarios", "gnss_outage.yaml"), encoding="utf-8") as f:
        sc = yaml.safe_load(f)
    sc["sensors"]["gnss_velocity"]["outages"] = [{"start_s": OUTAGE[0], "end_s": OUTAGE[1]}]
    sc["sensors"]["gnss_fix"]["outages"] = [{"start_s": OUTAGE[0], "end_s": OUTAGE[1]}]
    d = tempfile.mkdtemp(prefix="navc-outage-")
    path = os.path.join(d, "gnss_outage_short.yaml")
    with open(path, "w", encoding="utf-8") as f:
        yaml.safe_dump(sc, f)
    return path


def _steps_around(cor, truth, t_sw: float, before_s: float = 3.0, after_s: float = 5.0):
    """Largest step of (corrected − truth) between consecutive corrected samples with stamps in
    [t_sw − before_s, t_sw + after_s], per axis, relative to the published σ of the earlier one."""
    rows = [c for c in cor if t_sw - before_s <= c[0] <= t_sw + after_s and _key(c[0]) in truth]
    worst = (0.0, None)
    for a, b in zip(rows, rows[1:]):
        ta, tb = truth[_key(a[0])], truth[_key(b[0])]
        for ax in (0, 1):
            d = (b[1 + ax] - tb[ax]) - (a[1 + ax] - ta[ax])
            ratio = abs(d) / a[4 + ax]
            if ratio > worst[0]:
                worst = (ratio, dict(t=b[0], axis="en"[ax], step=d, sigma=a[4 + ax]))
    return worst, len(rows)


def test_gnss_outage_goes_autonomous_and_back_without_steps():
    duration_s, rate_factor = 340.0, 20.0
    scenario = _outage_scenario()
    baseline = ("ins_only_node", ["-r", "__node:=navc_ins_only", "-p", "filter.autonomous.enabled:=false",
                                  "-r", "/nav/corrected:=/ins_only/corrected", "-r", "/nav/error_estimate:=/ins_only/error_estimate",
                                  "-r", "/nav/odometry:=/ins_only/odometry", "-r", "/diagnostics:=/ins_only/diagnostics"],
                {"/ins_only/corrected": nk.OUTPUTS["/nav/corrected"]})
    r = run_in_netns(_run_sim_and_nodes, scenario, duration_s, rate_factor, extra_nodes=[baseline],
                     timeout_s=duration_s / rate_factor + 90)
    assert r["sim_rc"] == 0, r["sim_log"][-3000:]
    assert r["alive"], r["log"][-3000:]
    cor, est, truth = r["cor"], r["est"], r["truth"]
    assert len(cor) >= 0.99 * r["n_ins_expected"], (len(cor), r["n_ins_expected"])
    gnss = sorted(r["gnss"])
    last_before = max(t for t in gnss if t < OUTAGE[0])
    first_after = min(t for t in gnss if t >= OUTAGE[0])
    assert first_after >= OUTAGE[1] - 1e-6, (last_before, first_after)

    # the modes, in order, on both outputs
    labels = _collapse([c[3] for c in cor])
    assert (labels[1:] if labels[0] == "ins_only" else labels) == ["gnss", "autonomous", "gnss"], labels
    est_modes = _collapse([e["mode"] for e in est])
    assert est_modes == ["gnss", "autonomous", "gnss"], est_modes
    assert _collapse([e["source"] for e in est]) == ["gnss_velocity", "precession", "gnss_velocity"], \
        _collapse([e["source"] for e in est])

    # the switch into autonomous by stamps: the mode machine's stamp (first autonomous estimate:
    # stamp − mode_time_s) and the first corrected message labelled autonomous
    first_auto = next(e for e in est if e["mode"] == "autonomous")
    t_switch = first_auto["t"] - first_auto["mode_time"]
    t_label_auto = next(c[0] for c in cor if c[3] == "autonomous")
    t_label_back = next(c[0] for c in cor if c[0] > t_label_auto and c[3] == "gnss")
    first_back = next(e for e in est if e["t"] > t_switch and e["mode"] == "gnss")
    t_switch_back = first_back["t"] - first_back["mode_time"]
    print(f"\nGNSS outage {OUTAGE[0]:.0f}–{OUTAGE[1]:.0f} s (last GNSS stamp before {last_before:.2f} s, first after {first_after:.2f} s): "
          f"mode → autonomous at {t_switch:.3f} s (stamp; /nav/corrected label at {t_label_auto:.3f} s), → gnss at "
          f"{t_switch_back:.3f} s (label at {t_label_back:.3f} s); reason {first_auto['reason']!r}")
    assert OUTAGE[0] < t_switch <= OUTAGE[0] + AFTER_S + 1.0, t_switch
    assert t_label_auto <= OUTAGE[0] + AFTER_S + 1.0, t_label_auto
    assert "precession" in first_auto["reason"], first_auto["reason"]
    assert OUTAGE[1] - 1e-6 <= t_switch_back <= OUTAGE[1] + 1.0, t_switch_back
    assert t_label_back <= OUTAGE[1] + MAX_LATENCY_S + 1.0, t_label_back
    prec = [e for e in est if e["source"] == "precession"]
    assert len(prec) >= 0.9 * (OUTAGE[1] - OUTAGE[0] - AFTER_S), len(prec)
    assert all(t_switch <= e["t"] < OUTAGE[1] for e in prec), [e["t"] for e in prec if not t_switch <= e["t"] < OUTAGE[1]]

    # no step in the corrected velocity at either switch beyond 3 σ (σ as published)
    (w_in, at_in), n_in = _steps_around(cor, truth, t_label_auto)
    (w_out, at_out), n_out = _steps_around(cor, truth, t_label_back)
    print(f"largest corrected-velocity step / published σ: into autonomous {w_in:.2f} ({at_in}) over {n_in} samples; "
          f"back to gnss {w_out:.2f} ({at_out}) over {n_out} samples")
    assert n_in > 100 and n_out > 100, (n_in, n_out)
    assert w_in < 3.0 and w_out < 3.0, (at_in, at_out)

    # the velocity error over the outage: corrected vs raw INS vs the node with autonomous off
    # (INS-only prediction from the same GNSS-calibrated estimate)
    errs = _errors(cor, truth, OUTAGE[0], OUTAGE[1] + MAX_LATENCY_S)
    base = _errors(r["ins_only_node"]["cor"], truth, OUTAGE[0], OUTAGE[1] + MAX_LATENCY_S)
    raw, corrected, ins_only = _rms(errs, True), _rms(errs, False), _rms(base, False)
    peak = max(math.hypot(e[3], e[4]) for e in errs)
    peak_base = max(math.hypot(e[3], e[4]) for e in base)
    sig = [c for c in cor if OUTAGE[0] <= c[0] < OUTAGE[1] + MAX_LATENCY_S]
    print(f"over the outage ({len(errs)} samples): horizontal velocity RMS raw INS {raw:.4f} m/s, corrected (autonomous) "
          f"{corrected:.4f} m/s (peak {peak:.4f}), INS-only prediction {ins_only:.4f} m/s (peak {peak_base:.4f}); published σ "
          f"at the end of the outage {sig[-1][4]:.4f}/{sig[-1][5]:.4f} m/s; {r['wall']:.1f} s wall")
    assert len(errs) > 0.95 * (OUTAGE[1] - OUTAGE[0]) * SIM_RATE_HZ, len(errs)
    assert corrected < 0.1 * raw and peak < 0.05, (corrected, raw, peak)
    # the error stays inside the published σ (per axis, 3σ for 99 % of the samples)
    inside = sum(1 for e, c in zip(errs, (c for c in cor if OUTAGE[0] <= c[0] < OUTAGE[1] + MAX_LATENCY_S and _key(c[0]) in truth))
                 if abs(e[3]) <= 3 * c[4] and abs(e[4]) <= 3 * c[5])
    print(f"corrected error within 3 published σ on both axes: {inside}/{len(errs)} samples")
    assert inside >= 0.99 * len(errs), (inside, len(errs))
    # the INS-only prediction is printed, not judged: over a 100 s outage it is about as good as
    # the autonomous mode (offline over seeds: ratio 0.25–1.7); over the shipped 20 min outage the
    # autonomous mode wins by 20× (see the report of issue 10)
    assert len(base) > 0.9 * len(errs), len(base)


# ------------------------------------------------------------------------------------------------
# 3. refused precession angles while there is no external velocity

FAULT = (15.0, 30.0)     # log time of the fault
FLIGHT_S = 42.0
FAULT_RATE = 5.0         # × real time
REASON = {"nan": "not finite", "stuck": "stuck", "slow": "too slowly"}


def _fault_edit(fault: str):
    state = {"last": None, "n": 0}

    def edit(r):
        if r["kind"] != "precession":
            return [(r["kind"], r)]
        t = r["t_s"]
        if not FAULT[0] <= t < FAULT[1]:
            state["last"] = list(r["angles_rad"])
            return [("precession", nk.precession_msg(r))]
        q = dict(r)
        if fault == "nan":
            q["angles_rad"] = [float("nan"), r["angles_rad"][1], r["angles_rad"][2]]
        elif fault == "stuck":
            q["angles_rad"] = list(state["last"])       # bit-identical to the last good sample
        elif fault == "slow":                            # 100 Hz → 2 Hz
            state["n"] += 1
            if (state["n"] - 1) % 50:
                return []
        return [("precession", nk.precession_msg(q))]
    return edit


def _prec_pub(node, pubs):
    return {"precession": node.create_publisher("nav_correction_msgs/msg/PrecessionAngles", "/gyro/precession_angles", qos_depth=200)}




@pytest.mark.parametrize("fault", ["nan", "stuck", "slow"])
def test_refused_precession_angles_drop_autonomous_to_ins_only_and_recover(fault):
    records = fk.flight(FLIGHT_S, scenario="autonomous")
    t0 = time.monotonic()
    res = run_in_netns(fk.fly, records, FAULT_RATE, edit=_fault_edit(fault), setup=_prec_pub, kinds=("ins", "precession"),
                       diag_period_s=0.25, timeout_s=120)
    wall = time.monotonic() - t0
    assert res["alive"] and res["rc"] == 0, res["log"][-3000:]
    n_ins = sum(1 for r in records if r["kind"] == "ins")
    assert res["got_last"] and len(res["cor"]) == res["sent"]["ins"] == n_ins, (len(res["cor"]), res["sent"])
    cor = [(fk.rel_t(sec, ns), vx, vy, mode) for _, sec, ns, vx, vy, _vz, mode in res["cor"]]
    assert all(math.isfinite(c[1]) and math.isfinite(c[2]) for c in cor)
    s, e = FAULT

    def modes(a, b):
        return {c[3] for c in cor if a <= c[0] < b}

    # /nav/corrected (labelled with the mode at the horizon, max_latency_s behind its stamp)
    labels = _collapse([c[3] for c in cor])
    # (the label returns to autonomous at ≈ e: the mode machine at the horizon sees the first good
    # sample on arrival, max_latency_s early, and the label trails the horizon by as much; 0.5 s
    # of slack for the precession reader running ahead of the INS reader under load)
    m_before, m_fault, m_after = modes(AFTER_S + MAX_LATENCY_S + 0.5, s), modes(s + 2.5, e - 0.5), modes(e + 1.5, FLIGHT_S)
    # the filter status by the stamp it reports (estimate_time_s), not by arrival. That is the
    # estimator's time, which without velocity aiding advances once per fused sample or
    # predict_period_s (1 s), so it trails the horizon by up to 1 s; and the mode returns to
    # autonomous when the first good sample *arrives* (≈ max_latency_s before the horizon reaches
    # its stamp). Hence the window ends 2.5 s before the good angles resume (see the report of
    # issue 10: mode_time_s in the filter status can be negative for up to 1 s after a switch).
    filt = [(float(d["filter"][2]["estimate_time_s"]), d["filter"]) for _, d in res["diag"] if "filter" in d]
    in_fault = [f for h, f in filt if s + 1.5 <= h < e - 2.5]
    after = [f for h, f in filt if h >= e + 0.5]
    prec = [x for x in res["est"] if x[2] == "precession"]
    fused_in_fault = [x[1] for x in prec if s + 0.6 <= x[1] < e]
    fused_after = [x for x in prec if x[1] >= e]
    print(f"\n{fault}: /nav/corrected modes {labels}; filter statuses in the fault: "
          f"{sorted({(f[0], f[2]['mode']) for f in in_fault})}, e.g. {in_fault[len(in_fault) // 2][1] if in_fault else None!r}; "
          f"precession updates stamped in the fault {len(fused_in_fault)}, after it {len(fused_after)}; {wall:.1f} s wall")
    assert m_before == {"autonomous"}, m_before
    assert m_fault == {"ins_only"}, m_fault
    assert m_after == {"autonomous"}, m_after
    assert labels == ["ins_only", "autonomous", "ins_only", "autonomous"], labels
    assert len(in_fault) >= 3, filt
    for lv, msg, vals in in_fault:
        assert lv == fk.WARN and vals["mode"] == "ins_only", (lv, msg, vals["mode"])
        assert "autonomous mode unavailable" in msg and "precession angles" in msg and REASON[fault] in msg, msg
        assert REASON[fault] in vals["mode_reason"], vals["mode_reason"]
    # nothing from the refused angles was fused (a stuck pick-off is caught after 50 samples, 0.5 s)
    assert not fused_in_fault, fused_in_fault
    assert len(fused_after) >= (FLIGHT_S - e - MAX_LATENCY_S) - 3, len(fused_after)
    assert after, filt
    lv, msg, vals = after[-1]
    assert lv == fk.OK and vals["mode"] == "autonomous" and "precession angles fresh" in vals["mode_reason"], (lv, msg, vals)
    aid = fk.values(res, "aid precession")
    assert int(aid["rejected_invalid"]) > 0, aid
    assert "precession angles refused" in res["log"] and "precession angles usable again" in res["log"], res["log"][-2000:]
