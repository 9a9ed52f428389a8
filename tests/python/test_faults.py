"""Fault injection against nav_correction_node over real DDS (issue 9).

Each test flies a short simulated flight (`navc simulate`, the manoeuvres scenario with a large
INS error so the correction is visible) through a fresh node, injects one fault on the way — late,
shifted, out-of-range, duplicated or wrong samples, a second publisher, a stopped stream, a busy
CPU — and checks three things: the navigation output stays right (or recovers within a stated
time), the fault is counted, and it is visible in /diagnostics. The measured numbers are printed
(`pytest -s`) for docs/ros.md.

Every test body runs inside `run_in_netns` (a private network namespace with only `lo`), and
every wait is on a condition with a timeout (see faultkit.fly).

Conventions: "error" is the corrected (or raw INS) horizontal velocity against the simulator's
truth at the INS stamp; a window's error is the per-axis RMS (as in test_node), `peak` the largest
single-sample horizontal magnitude, `worst 1 s` the largest per-axis RMS over 1 s of log time.
Times named t are log (sim) time in s.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import tempfile
import threading
import time

import pytest

import navros
from navros.hermetic import run_in_netns
import faultkit as fk
import nodekit as nk

pytestmark = pytest.mark.real_rclpy

BIG = nk.BIG_ERRORS
RATE = 10.0  # default replay rate factor: 100 Hz INS → 1 kHz


def _latency(latency_s):
    return {**BIG, "sensors": {"gnss_velocity": {"latency_s": latency_s}}}


def _gnss_in(records, t0, t1):
    return [r for r in records if r["kind"] == "gnss_velocity" and t0 <= r["stamp_s"] < t1]


def _aid_edit(kind, t0, t1, change):
    """An edit that applies `change(record copy)` to the `kind` records stamped in [t0, t1)."""
    def edit(r):
        if r["kind"] == kind and t0 <= r["stamp_s"] < t1:
            r = change(dict(r))
        return [(r["kind"], r)]
    return edit


def _settled_after(errs, t0, threshold):
    """Log time after t0 from which every corrected sample's horizontal error stays below
    threshold (inf: not settled 1 s before the end of the flight)."""
    last_bad = t0
    for e in errs:
        if e[0] >= t0 and math.hypot(e[3], e[4]) >= threshold:
            last_bad = e[0]
    return float("inf") if errs and last_bad > errs[-1][0] - 1.0 else last_bad - t0


def _first_fused_after(res, source, t0):
    ts = [t for _, t, s, acc, *_ in res["est"] if s == source and acc and t >= t0]
    return (min(ts) - t0) if ts else float("inf")


# ------------------------------------------------------------------------------------------------
# 1. GNSS latency within the fusion horizon
@pytest.mark.parametrize("latency_s", [0.3, 0.5])
def test_gnss_latency_within_the_horizon_is_fused_at_its_stamp(latency_s):
    rec = fk.flight(30.0, _latency(latency_s))
    truth, ins = fk.truth_and_ins(rec)
    # 5×: the 1 s horizon leaves (1 − latency) s of sim time = 100 ms wall or more for delivery jitter
    r = run_in_netns(fk.fly, rec, 5.0, timeout_s=90)
    aid = fk.values(r, "aid gnss_velocity")
    gin = fk.values(r, "input /gnss/velocity")
    filt = fk.values(r, "filter")
    w = fk.window(fk.errors(r["cor"], truth, ins), 10.0)
    last_ins = max(ins)
    due = len([g for g in rec if g["kind"] == "gnss_velocity" and g["stamp_s"] <= last_ins - 1.0])
    fused, received = int(aid["fused"]), int(aid["received"])
    print(f"\nGNSS latency {latency_s} s: fused {fused}/{received} processed ({fused / received:.2%}; {due} sent before the horizon), "
          f"late {aid['late']}, gated {aid['rejected_gate']}; velocity RMS after 10 s raw {w['raw']:.4f} m/s, corrected {w['cor']:.4f} m/s "
          f"({w['raw'] / w['cor']:.0f}×)")
    assert r["got_last"] and r["alive"], r["log"][-2000:]
    assert fused >= 0.99 * received and fused >= 0.99 * due, aid
    assert aid["late"] == "0" and gin["late"] == "0" and filt["late"] == "0", (aid, gin, filt)
    assert w["n"] > 1500 and w["cor"] * 4 <= w["raw"], w


# ------------------------------------------------------------------------------------------------
# 2. a forward jump of every stamp (a source restarted on another clock)
@pytest.mark.parametrize("jump_s", [3600, int(50 * 365.25 * 86400)], ids=["1h", "50y"])
def test_forward_time_jump_restarts_the_estimator_once_and_it_reconverges(jump_s):
    rec = fk.flight(40.0, BIG)
    truth, ins = fk.truth_and_ins(rec)
    t_jump = 15.0

    def edit(r):
        m = nk.message(r)
        if fk.stamp_of(r) >= t_jump - 0.005:
            m.header.stamp.sec += jump_s
        return [(r["kind"], m)]

    last = nk.time_msg([x for x in rec if x["kind"] == "ins"][-1]["t_s"])
    r = run_in_netns(fk.fly, rec, RATE, edit=edit, last_ins_stamp=(last.sec + jump_s, last.nanosec), timeout_s=90)
    errs = fk.errors(r["cor"], truth, ins, shift_of=lambda sec: jump_s if sec >= jump_s else 0)
    before = fk.window(errs, 10.0, t_jump)
    after = fk.window(errs, t_jump + 10.0)
    settle = _settled_after(errs, t_jump, 0.1)
    filt = fk.values(r, "filter")
    warned = [d["filter"][1] for w, d in r["diag"] if "new INS time base" in d["filter"][1]]
    # right after the restart the estimate starts from zero: raw INS goes out, flagged ins_only,
    # until the first aid reaches the 1 s fusion horizon
    modes = {}
    for e in errs:
        if t_jump - 0.005 <= e[0] < t_jump + 1.5:
            modes.setdefault(e[5], []).append(e[0])
    spans = {m: f"{min(ts):.2f}…{max(ts):.2f}" for m, ts in modes.items()}
    print(f"\nINS stamps jump +{jump_s} s at t = {t_jump} s: resets {filt['resets']}, time_outliers {filt['time_outliers']}; "
          f"RMS before {before['cor']:.4f} m/s; from 10 s after: raw {after['raw']:.4f}, corrected {after['cor']:.4f} m/s "
          f"(peak {after['cor_peak']:.4f}); every sample < 0.1 m/s from {settle:.2f} s after the jump; modes after it {spans}; "
          f"{len(warned)} filter WARN reports of the restart")
    assert r["got_last"] and r["alive"], r["log"][-2000:]
    assert filt["resets"] == "1", filt
    assert "INS time base changed" in r["log"], r["log"][-2000:]
    assert warned, "the restart never showed in the filter status"
    # every INS produced a corrected output (the 5 confirming samples are replayed after the restart)
    assert len(r["cor"]) == r["sent"]["ins"], (len(r["cor"]), r["sent"])
    assert after["n"] > 1000 and after["cor"] < 0.1 and after["cor"] < 0.25 * after["raw"], after


# ------------------------------------------------------------------------------------------------
# 3. one INS sample stamped far off the time base
@pytest.mark.parametrize("stamp_sec", [0, -2 ** 31, 2 ** 31 - 1], ids=["zero", "int32_min", "int32_max"])
def test_a_single_ins_outlier_stamp_is_dropped_and_counted(stamp_sec):
    rec = fk.flight(30.0, BIG)
    truth, ins = fk.truth_and_ins(rec)
    t_at = 20.0

    def edit(r):
        if r["kind"] == "ins" and fk.key(r["t_s"]) == t_at:
            bad = nk.message(r)
            bad.header.stamp.sec, bad.header.stamp.nanosec = stamp_sec, 0
            return [("ins", r), ("ins", bad)]
        return [(r["kind"], r)]

    r = run_in_netns(fk.fly, rec, RATE, edit=edit, timeout_s=90)
    filt = fk.values(r, "filter")
    iin = fk.values(r, "input /ins/solution")
    errs = fk.errors(r["cor"], truth, ins)
    after = fk.window(errs, t_at + 0.01)
    leaked = [c for c in r["cor"] if (c[1], c[2]) == (stamp_sec, 0)]
    warned = [d["filter"] for w, d in r["diag"] if "off the INS time base" in d["filter"][1]]
    print(f"\nINS outlier stamped {stamp_sec} s at t = {t_at} s: resets {filt['resets']}, time_outliers {filt['time_outliers']}, "
          f"input rejected {iin['rejected']}; corrected {len(r['cor'])} for {r['sent']['ins']} INS sent; after it: raw "
          f"{after['raw']:.4f}, corrected {after['cor']:.4f} m/s; filter WARN reports {len(warned)}")
    assert r["got_last"] and r["alive"], r["log"][-2000:]
    assert filt["resets"] == "0", filt
    assert int(filt["time_outliers"]) >= 1 and int(iin["rejected"]) >= 1, (filt, iin)
    assert not leaked, leaked[:3]
    assert len(r["cor"]) == r["sent"]["ins"] - 1, (len(r["cor"]), r["sent"])
    assert warned and warned[0][0] == fk.WARN, "the dropped outlier never showed in the filter status"
    assert after["n"] > 800 and after["cor"] < 0.1 and after["cor"] < 0.25 * after["raw"], after


# ------------------------------------------------------------------------------------------------
# 4. a GNSS velocity step, with and without the gate
@nk.reaped
def _two_flights(rec, edit, rate, params2):
    return fk.fly.__wrapped__(rec, rate, edit=edit), fk.fly.__wrapped__(rec, rate, edit=edit, params=params2)


@nk.reaped
def _step_pair(rec, edit, rate):
    # 5 Hz diagnostics: the 5 s fault is 0.5 s of wall clock
    gated = fk.fly.__wrapped__(rec, rate, edit=edit, diag_period_s=0.2)
    ungated = fk.fly.__wrapped__(rec, rate, edit=edit, diag_period_s=0.2,
                                 params={"filter": {"gnss_velocity": {"gate": {"probability": None}}}})
    return gated, ungated


@pytest.mark.parametrize("step_mps", [5.0, 50.0])
def test_gnss_velocity_step_is_gated_and_gnss_fused_again_after(step_mps):
    rec = fk.flight(40.0, BIG)
    truth, ins = fk.truth_and_ins(rec)
    t0, t1 = 15.0, 20.0

    def change(g):
        g["vel_enu_mps"] = [g["vel_enu_mps"][0] + step_mps, *g["vel_enu_mps"][1:]]
        return g

    n_fault = len(_gnss_in(rec, t0, t1))
    res = run_in_netns(_step_pair, rec, _aid_edit("gnss_velocity", t0, t1, change), RATE, timeout_s=120)
    out = {}
    for name, r in zip(("gated", "ungated"), res):
        assert r["got_last"] and r["alive"], r["log"][-2000:]
        errs = fk.errors(r["cor"], truth, ins)
        out[name] = dict(during=fk.window(errs, t0, t1), after=fk.window(errs, t0), fused_after=_first_fused_after(r, "gnss_velocity", t1),
                         settle=_settled_after(errs, t1, 0.1), end=fk.window(errs, 35.0), aid=fk.values(r, "aid gnss_velocity"),
                         diss=fk.values(r, "aid diss"), warn=[d["aid gnss_velocity"] for w, d in r["diag"]
                                                             if d["aid gnss_velocity"][0] == fk.WARN])
    g, u = out["gated"], out["ungated"]
    for name, o in out.items():
        print(f"\nGNSS east +{step_mps} m/s for {t1 - t0:.0f} s ({name}): rejected_gate {o['aid']['rejected_gate']}/{n_fault}, "
              f"peak error during {o['during']['cor_peak']:.3f} m/s, peak from the fault on {o['after']['cor_peak']:.3f} m/s "
              f"at t = {o['after']['t_peak']:.2f}, RMS over the last 5 s {o['end']['cor']:.3f}; GNSS fused again {o['fused_after']:.3f} s "
              f"after the fault; every sample < 0.1 m/s from {o['settle']:.2f} s after; DISS rejected_gate {o['diss']['rejected_gate']}; {len(o['warn'])} aid WARN reports")
    assert int(g["aid"]["rejected_gate"]) >= 0.8 * n_fault, g["aid"]
    assert g["during"]["cor_peak"] < 0.5, g["during"]
    assert g["fused_after"] <= 3.0, g["fused_after"]
    assert any("rejecting" in m and "gated" in m for _, m, _ in g["warn"]), "the gating never showed in the aid status"
    assert g["after"]["cor_peak"] < u["after"]["cor_peak"], (g["after"], u["after"])


# ------------------------------------------------------------------------------------------------
# 5. a GNSS velocity error ramping slowly up (harder to catch than a step)
def test_gnss_slow_ramp_keeps_the_corrected_error_bounded():
    rec = fk.flight(90.0, BIG)
    truth, ins = fk.truth_and_ins(rec)
    t0, t1, top = 15.0, 75.0, 10.0

    def change(g):
        g["vel_enu_mps"] = [g["vel_enu_mps"][0] + top * min(1.0, (g["stamp_s"] - t0) / (t1 - t0)), *g["vel_enu_mps"][1:]]
        return g

    # the same flight without lock-out recovery (gate.recovery_s 0), for comparison only: it
    # shows what the recovery after 30 s of rejections does to the estimate
    r, r_norec = run_in_netns(_two_flights, rec, _aid_edit("gnss_velocity", t0, 1e9, change), RATE,
                              {"filter": {"gnss_velocity": {"gate": {"recovery_s": 0.0}}}}, timeout_s=120)
    assert r["got_last"] and r["alive"], r["log"][-2000:]
    errs = fk.errors(r["cor"], truth, ins)
    w = fk.window(errs, t0)
    w_norec = fk.window(fk.errors(r_norec["cor"], truth, ins), t0)
    gated = [t for _, t, s, acc, gt, *_ in r["est"] if s == "gnss_velocity" and gt and t >= t0]
    first_gate = min(gated) if gated else float("nan")
    aid, diss = fk.values(r, "aid gnss_velocity"), fk.values(r, "aid diss")
    fused_in_ramp = [t for _, t, s, acc, *_ in r["est"] if s == "gnss_velocity" and acc and t >= t0]
    # the error over time, 5 s bins
    bins = []
    for b in range(int(t0), 90, 5):
        x = fk.window(errs, b, b + 5)
        bins.append(f"{b}-{b + 5}: {x['cor_peak']:.2f}/{x['cor']:.2f}")
    ramp_at_gate = top * (first_gate - t0) / (t1 - t0)
    # The bound, from the flight's own INS error. Had the node simply stopped using GNSS when the
    # ramp began and frozen its error estimate there, its corrected error would be its error at
    # t0 plus how far the raw INS error has drifted since: max |e_raw(t) − e_raw(t0)|, which the
    # log's truth gives (a Schuler-bounded drift of some tenths of m/s over this minute). DISS is
    # healthy throughout, so the node should do at least that well; allow 0.1 m/s on top (the
    # corrected error's own level before the ramp is ≈ 0.02). Following the ramp would break it
    # by metres per second.
    r0 = min((e for e in errs if e[0] >= t0), key=lambda e: e[0])
    drift = max(math.hypot(e[1] - r0[1], e[2] - r0[2]) for e in errs if e[0] >= t0)
    bound = drift + 0.1
    sd = [(t, sx) for _, t, s, acc, gt, nis, mode, sx, sy in r["est"] if s == "diss"]
    sd_at = lambda t: min(sd, key=lambda x: abs(x[0] - t))[1]
    print(f"\nGNSS east ramp 0 → +{top} m/s over t = {t0:.0f}…{t1:.0f} s, held to the end: gate first rejects at t = {first_gate:.2f} s "
          f"(ramp {ramp_at_gate:.3f} m/s); GNSS fused in the ramp {len(fused_in_ramp)} (last at t = {max(fused_in_ramp, default=float('nan')):.2f}), "
          f"rejected_gate {aid['rejected_gate']}, gate_resets {aid['gate_resets']}; DISS rejected_gate {diss['rejected_gate']}; "
          f"peak corrected error {w['cor_peak']:.3f} m/s at t = {w['t_peak']:.2f} (bound {bound:.3f} = raw drift since t0 "
          f"{drift:.3f} + 0.1; raw INS peak {w['raw_peak']:.3f}); published σ(dvx) {sd_at(t0 + 10):.3f} at t = {t0 + 10:.0f}, "
          f"{sd_at(t0 + 40):.3f} at {t0 + 40:.0f}, {sd_at(89.0):.3f} at 89; peak/RMS corrected per 5 s: {'; '.join(bins)}. "
          f"Without lock-out recovery (gate.recovery_s 0): peak {w_norec['cor_peak']:.3f} m/s at t = {w_norec['t_peak']:.2f}")
    assert w["cor_peak"] < bound, f"corrected error peaked at {w['cor_peak']:.3f} m/s at t = {w['t_peak']:.2f} s (bound {bound:.3f})"


# ------------------------------------------------------------------------------------------------
# 6. DISS faults: invalid samples (rejected on arrival) and a ground-speed step (gated)
def test_diss_invalid_samples_are_rejected_and_a_speed_step_is_gated():
    rec = fk.flight(50.0, BIG)
    truth, ins = fk.truth_and_ins(rec)
    drift = (15.0, 20.0)
    negative = (22.0, 27.0)
    step = (30.0, 35.0)

    def edit(r):
        if r["kind"] == "diss":
            t = r["stamp_s"]
            r = dict(r)
            if drift[0] <= t < drift[1]:
                r["drift_angle_rad"] = 10.0
            elif negative[0] <= t < negative[1]:
                r["ground_speed_mps"] = -abs(r["ground_speed_mps"])
            elif step[0] <= t < step[1]:
                r["ground_speed_mps"] += 20.0
        return [(r["kind"], r)]

    diss = [r for r in rec if r["kind"] == "diss"]
    n_invalid = sum(1 for d in diss if drift[0] <= d["stamp_s"] < drift[1] or negative[0] <= d["stamp_s"] < negative[1])
    n_step = sum(1 for d in diss if step[0] <= d["stamp_s"] < step[1])
    # 5 Hz diagnostics: each 5 s fault is 0.5 s of wall clock
    r = run_in_netns(fk.fly, rec, RATE, edit=edit, diag_period_s=0.2, timeout_s=90)
    assert r["got_last"] and r["alive"], r["log"][-2000:]
    errs = fk.errors(r["cor"], truth, ins)
    inv = fk.window(errs, drift[0], negative[1])
    inv_worst, _ = fk.rolling_rms(errs, drift[0], negative[1])
    stp = fk.window(errs, step[0], step[1] + 1.0)
    din, aid = fk.values(r, "input /doppler/velocity"), fk.values(r, "aid diss")
    warn = [d["aid diss"][1] for w, d in r["diag"] if d["aid diss"][0] == fk.WARN]
    print(f"\nDISS drift angle 10 rad and negative ground speed, {n_invalid} samples: input rejected {din['rejected']}, aid "
          f"rejected_invalid {aid['rejected_invalid']}; corrected RMS {inv['cor']:.4f} m/s, worst 1 s {inv_worst:.4f}, peak "
          f"{inv['cor_peak']:.4f}. Ground speed +20 m/s, {n_step} samples: rejected_gate {aid['rejected_gate']}, peak error "
          f"{stp['cor_peak']:.4f} m/s; {len(warn)} aid WARN reports (e.g. {warn[:1]})")
    assert int(din["rejected"]) == n_invalid and int(aid["rejected_invalid"]) == n_invalid, (din, aid)
    assert inv["cor_peak"] < 0.1, inv
    assert int(aid["rejected_gate"]) >= 0.8 * n_step, aid
    assert stp["cor_peak"] < 0.5, stp
    assert any("invalid" in m for m in warn) and any("gated" in m for m in warn), warn


# ------------------------------------------------------------------------------------------------
# 7. an overconfident GNSS receiver
def test_overconfident_gnss_covariance_is_floored():
    rec = fk.flight(60.0, BIG)
    truth, ins = fk.truth_and_ins(rec)
    t0, t1 = 15.0, 25.0

    def change(g):
        g["covariance_m2ps2"] = [1e-12, 0.0, 0.0, 0.0, 1e-12, 0.0, 0.0, 0.0, 1e-12]
        return g

    n_fault = len(_gnss_in(rec, t0, t1))
    r = run_in_netns(fk.fly, rec, RATE, edit=_aid_edit("gnss_velocity", t0, t1, change), timeout_s=90)
    assert r["got_last"] and r["alive"], r["log"][-2000:]
    errs = fk.errors(r["cor"], truth, ins)
    pre = fk.window(errs, 10.0, t0)
    during = fk.window(errs, t0, t1)
    after = fk.window(errs, t1, t1 + 30.0)
    worst, at = fk.rolling_rms(errs, t0, t1 + 30.0)
    aid = fk.values(r, "aid gnss_velocity")
    print(f"\nGNSS covariance 1e-12 for {t1 - t0:.0f} s ({n_fault} samples): floored {aid['floored']}, rejected_gate "
          f"{aid['rejected_gate']}; corrected RMS before {pre['cor']:.4f} (peak {pre['cor_peak']:.4f}), during {during['cor']:.4f} "
          f"(peak {during['cor_peak']:.4f}), 30 s after {after['cor']:.4f} m/s (peak {after['cor_peak']:.4f}); worst 1 s {worst:.4f} at t = {at:.1f}")
    assert int(aid["floored"]) > 0, aid
    assert during["cor_peak"] < 0.1 and after["cor_peak"] < 0.1, (during, after)


# ------------------------------------------------------------------------------------------------
# 8. a GNSS covariance that is not positive definite, GNSS the only aid
def test_non_positive_definite_gnss_covariance_is_rejected_and_the_mode_drops():
    rec = fk.flight(40.0, BIG)
    truth, ins = fk.truth_and_ins(rec)
    t0, t1 = 15.0, 25.0

    def change(g):
        g["covariance_m2ps2"] = [1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        return g

    n_fault = len(_gnss_in(rec, t0, t1))
    # 5× and 4 Hz diagnostics: the 10 s fault spans 2 s of wall clock, 8 reports
    r = run_in_netns(fk.fly, rec, 5.0, edit=_aid_edit("gnss_velocity", t0, t1, change), kinds=("ins", "gnss_velocity"),
                     params={"filter": {"diss": {"enabled": False}}}, diag_period_s=0.25, timeout_s=90)
    assert r["got_last"] and r["alive"], r["log"][-2000:]
    aid, gin = fk.values(r, "aid gnss_velocity"), fk.values(r, "input /gnss/velocity")
    modes = [(fk.key(fk.rel_t(c[1], c[2])), c[6]) for c in r["cor"]]
    late_gnss = [t for t, m in modes if t0 + 3.0 < t < t1 and m != "ins_only"]
    dropped = min((t for t, m in modes if t >= t0 and m == "ins_only"), default=float("nan"))
    back = min((t for t, m in modes if t >= t1 and m == "gnss"), default=float("nan"))
    # a report whose horizon is within max_latency_s (1 s) of t1 was made after INS past t1: the
    # valid GNSS stamped after the fault may already be in, and the aid rightly fresh again
    during = fk.diags_by_estimate(r, t0 + 1.0, t1 - 1.0)
    levels = [(d["filter"][0], d["aid gnss_velocity"][0]) for d in during]
    print(f"\nGNSS covariance [[1,2],[2,1]] for {t1 - t0:.0f} s ({n_fault} samples), no DISS: aid rejected_invalid "
          f"{aid['rejected_invalid']}, input rejected {gin['rejected']}; mode ins_only from t = {dropped:.2f} s "
          f"({dropped - t0:.2f} s into the fault), gnss again at t = {back:.2f} s ({back - t1:.2f} s after); (filter, aid) levels "
          f"during: {levels}; e.g. filter: {during[-1]['filter'][1] if during else None!r}")
    assert int(aid["rejected_invalid"]) == n_fault and int(gin["rejected"]) == n_fault, (aid, gin)
    assert not late_gnss, f"mode not ins_only at {late_gnss[:5]}…"
    assert all(m == "gnss" for t, m in modes if 10.0 < t < t0), "mode before the fault"
    assert back - t1 < 1.5, back
    assert during and all(f != fk.OK or a != fk.OK for f, a in levels), levels
    assert all(a == fk.WARN for f, a in levels[1:]), levels


# ------------------------------------------------------------------------------------------------
# 9. two INS publishers on /ins/solution
def test_two_ins_publishers_follow_the_first_then_switch_when_it_stops():
    rec = fk.flight(34.0, BIG)
    truth, ins = fk.truth_and_ins(rec)
    both, only2 = 12.0, 22.0  # first alone until `both`; both until `only2`; then the second alone

    def setup(node, pubs):
        return {"ins2": nk.ForeignPublisher("nav_correction_msgs/msg/InsSolution", "/ins/solution", name="ins2")}

    def edit(r):
        if r["kind"] != "ins":
            return [(r["kind"], r)]
        second = dict(r, vel_enu_mps=[r["vel_enu_mps"][0] + 2.0, *r["vel_enu_mps"][1:]])
        if r["t_s"] < both - 0.005:
            return [("ins", r)]
        if r["t_s"] < only2 - 0.005:
            return [("ins", r), ("ins2", second)]
        return [("ins2", second)]

    r = run_in_netns(fk.fly, rec, 5.0, edit=edit, setup=setup, timeout_s=90)
    assert r["got_last"] and r["alive"], r["log"][-2000:]
    errs = fk.errors(r["cor"], truth, ins)
    dual = fk.window(errs, both, only2)
    during = fk.diags_by_estimate(r, both + 2.0, only2 - 0.5)
    seen = [(d["input /ins/solution"][0], d["input /ins/solution"][2]["publishers"], d["input /ins/solution"][2]["ignored"],
             d["filter"][0]) for d in during]
    iin = fk.values(r, "input /ins/solution")
    stamps = sorted(fk.key(fk.rel_t(c[1], c[2])) for c in r["cor"])
    after = [t for t in stamps if t >= only2 - 0.005]
    gap = after[0] - only2 if after else float("inf")
    w2 = fk.window(errs, only2)
    print(f"\nsecond INS publisher (+2 m/s) from t = {both} s, the first stops at t = {only2} s: during both, (level, publishers, "
          f"ignored, filter level) {seen[:2]}…{seen[-1:]}; corrected RMS {dual['cor']:.4f} m/s, peak {dual['cor_peak']:.4f}; "
          f"ignored {iin['ignored']}, publisher_switches {iin['publisher_switches']}; first corrected from the second {gap:.2f} s "
          f"(log) after the first stopped, {len(after)} corrected from it (error {w2['cor']:.3f} m/s: its +2 m/s bias)")
    assert during, "no /diagnostics while both published"
    assert all(lv == fk.WARN and p == "2" and int(ig) > 0 and fl == fk.WARN for lv, p, ig, fl in seen), seen
    assert dual["cor_peak"] < 0.1, dual
    assert int(iin["publisher_switches"]) >= 1, iin
    n2 = r["sent"]["ins2"] - len([x for x in rec if x["kind"] == "ins" and both - 0.005 <= x["t_s"] < only2 - 0.005])
    assert len(after) > 0.5 * n2, (len(after), n2)


# ------------------------------------------------------------------------------------------------
# 10. every GNSS sample twice
def test_duplicated_gnss_samples_are_fused_once_and_counted():
    rec = fk.flight(30.0, BIG)
    r = run_in_netns(fk.fly, rec, RATE, edit=lambda x: [(x["kind"], x)] * (2 if x["kind"] == "gnss_velocity" else 1), timeout_s=90)
    assert r["got_last"] and r["alive"], r["log"][-2000:]
    aid, filt = fk.values(r, "aid gnss_velocity"), fk.values(r, "filter")
    n = len(_gnss_in(rec, -1, 1e9))
    last_ins = max(x["t_s"] for x in rec if x["kind"] == "ins")
    due = len(_gnss_in(rec, -1, last_ins - 1.0))
    dup, fused, received = int(aid["duplicate"]), int(aid["fused"]), int(aid["received"])
    print(f"\nevery GNSS sample twice ({n} unique, {r['sent']['gnss_velocity']} sent): duplicate {dup}, fused {fused} "
          f"({fused / due:.2%} of the {due} before the horizon), received {received}, filter duplicates {filt['duplicates']}")
    assert abs(dup - n) <= 1, aid
    assert fused >= 0.99 * due and fused <= due, aid
    assert fused >= 0.99 * (received - dup), aid


# ------------------------------------------------------------------------------------------------
# 11. INS samples with 1e300 and NaN
BAD_INS = [("velocity x", lambda r: r.update(vel_enu_mps=[1e300, *r["vel_enu_mps"][1:]])),
           ("velocity y", lambda r: r.update(vel_enu_mps=[r["vel_enu_mps"][0], float("nan"), r["vel_enu_mps"][2]])),
           ("velocity z", lambda r: r.update(vel_enu_mps=[*r["vel_enu_mps"][:2], -1e300])),
           ("latitude", lambda r: r.update(lat_rad=float("nan"))),
           ("longitude", lambda r: r.update(lon_rad=1e300)),
           ("altitude", lambda r: r.update(alt_m=float("nan"))),
           ("specific force", lambda r: r.update(specific_force_enu_mps2=[1e300, 0.0, 9.81])),
           ("yaw", lambda r: r.update(yaw_rad=float("nan"))),
           ("platform rate", lambda r: r.update(platform_rate_rps=[0.0, float("nan"), 0.0])),
           ("everything 1e300", lambda r: r.update(lat_rad=1e300, lon_rad=1e300, alt_m=1e300, vel_enu_mps=[1e300] * 3,
                                                   specific_force_enu_mps2=[1e300] * 3, roll_rad=1e300, pitch_rad=1e300,
                                                   yaw_rad=1e300, platform_rate_rps=[1e300] * 3)),
           ("everything NaN", lambda r: r.update(lat_rad=math.nan, lon_rad=math.nan, alt_m=math.nan, vel_enu_mps=[math.nan] * 3,
                                                 specific_force_enu_mps2=[math.nan] * 3, roll_rad=math.nan, pitch_rad=math.nan,
                                                 yaw_rad=math.nan, platform_rate_rps=[math.nan] * 3))]


def test_ins_with_huge_or_nan_values_never_reaches_an_output():
    rec = fk.flight(25.0, BIG)
    truth, ins = fk.truth_and_ins(rec)
    # one bad sample (stamped 5 ms after a good one) at t = 10.00, 10.50, 11.00, …, and a burst of
    # 20 consecutive bad ones at t = 20
    at = {fk.key(10.0 + 0.5 * i): f for i, (_, f) in enumerate(BAD_INS)}
    burst = {fk.key(20.0 + 0.01 * i) for i in range(20)}

    def edit(r):
        if r["kind"] == "ins" and (fk.key(r["t_s"]) in at or fk.key(r["t_s"]) in burst):
            bad = fk.with_stamp(r, r["t_s"] + 0.005)
            at.get(fk.key(r["t_s"]), BAD_INS[-1][1])(bad)
            return [("ins", r), ("ins", bad)]
        return [(r["kind"], r)]

    n_bad = len(at) + len(burst)
    r = run_in_netns(fk.fly, rec, RATE, edit=edit, outputs=("cor", "odo", "diag"), timeout_s=90)
    assert r["got_last"] and r["alive"], r["log"][-2000:]
    iin, filt = fk.values(r, "input /ins/solution"), fk.values(r, "filter")
    bad_cor = [c for c in r["cor"] if not all(math.isfinite(v) and abs(v) <= 3000 for v in c[3:6])]
    bad_odo = [o for o in r["odo"] if not all(math.isfinite(v) and abs(v) <= 3000 for v in o[3:6])]
    odd_stamps = [c for c in r["cor"] if round(c[2] / 1e6) % 10 == 5]  # the bad ones were stamped x.xx5 s
    w = fk.window(fk.errors(r["cor"], truth, ins), 10.0)
    print(f"\n{n_bad} INS samples with 1e300/NaN fields: input rejected {iin['rejected']}, filter rejected_input {filt['rejected_input']}; "
          f"corrected {len(r['cor'])}, odometry {len(r['odo'])} for {r['sent']['ins'] - n_bad} good INS; non-finite or > 3000 m/s: "
          f"{len(bad_cor)} corrected, {len(bad_odo)} odometry; corrected RMS after 10 s {w['cor']:.4f} m/s; "
          f"INS input received {iin['received']} late {iin['late']} lost {iin['lost']}, filter accepted {filt['inputs_accepted']} "
          f"late {filt['late']} time_outliers {filt['time_outliers']}; publish_failures {filt['publish_failures']}")
    ins_t = sorted(ins)
    for name, rows in (("corrected", r["cor"]), ("odometry", r["odo"])):
        missing = nk.gaps([fk.rel_t(c[1], c[2]) for c in rows], ins_t[0], 0.01, ins_t[-1])
        if missing:
            print(f"{name}: stamps missing (first, last, count): {missing[:12]}")
    assert not bad_cor and not bad_odo, (bad_cor[:2], bad_odo[:2])
    assert not odd_stamps, odd_stamps[:3]
    assert int(iin["rejected"]) == n_bad and int(filt["rejected_input"]) == n_bad, (iin, filt)
    # every good INS reached the filter, in order: a transport loss or reordering on the way in
    # is named before the count below
    assert int(iin["received"]) == r["sent"]["ins"] and int(iin["lost"]) == 0, f"INS lost on the way to the node: {iin}"
    assert int(iin["late"]) == 0 and int(filt["late"]) == 0 and int(filt["time_outliers"]) == 0, (iin, filt)
    assert len(r["cor"]) == len(r["odo"]) == r["sent"]["ins"] - n_bad
    assert w["cor"] < 0.1, w


def test_a_player_behind_schedule_still_takes_every_output():
    """A player behind schedule (a busy machine) still takes what its subscriptions received while
    it catches up, so the keep-last collectors (depth 1000) drop nothing: stalled 1.5 s at t = 5 s
    (1500 INS to publish at once), it loses no stamp on either output topic. A player that only
    published would lose the same stamps on both topics while the node's input counters stay
    clean (docs/testing.md, "History of the harness")."""
    rec = fk.flight(25.0, BIG)
    truth, ins = fk.truth_and_ins(rec)
    stalled = []

    def edit(r):
        if r["kind"] == "ins" and fk.key(r["t_s"]) == fk.key(5.0) and not stalled:
            stalled.append(time.monotonic())
            time.sleep(1.5)   # no spinning: the process is busy elsewhere
        return [(r["kind"], r)]

    r = run_in_netns(fk.fly, rec, RATE, edit=edit, outputs=("cor", "odo", "diag"), timeout_s=90)
    assert r["got_last"] and r["alive"], r["log"][-2000:]
    iin = fk.values(r, "input /ins/solution")
    missing = {name: nk.gaps([fk.rel_t(c[1], c[2]) for c in rows], min(ins), 0.01, max(ins))
               for name, rows in (("corrected", r["cor"]), ("odometry", r["odo"]))}
    w = fk.window(fk.errors(r["cor"], truth, ins), 10.0)
    print(f"\nplayer stalled 1.5 s at t = 5 s: {len(r['cor'])} corrected, {len(r['odo'])} odometry for {r['sent']['ins']} INS; "
          f"INS input received {iin['received']} lost {iin['lost']}; missing {missing}; corrected RMS after 10 s {w['cor']:.4f} m/s")
    assert int(iin["received"]) == r["sent"]["ins"] and int(iin["lost"]) == 0, iin
    assert missing == {"corrected": [], "odometry": []}, missing
    assert len(r["cor"]) == len(r["odo"]) == r["sent"]["ins"]
    assert w["cor"] < 0.1, w


# ------------------------------------------------------------------------------------------------
# 12. SIGINT exits within 1 s
PROBE_TOPICS = {
    **nk.OUTPUTS,
    "/rosout": "rcl_interfaces/msg/Log",
    "/nav_correction_node/parameter_result": "std_msgs/msg/String",
    **{topic: ty for k, (ty, topic) in nk.INPUTS.items() if k != "gnss_fix"},
}
# the second probe: its own process and participant, a reader on every node topic; it leaves
# (exits) once each reader on a node publication matched
PROBE_SCRIPT = r"""
import sys, json, navros
topics = json.loads(sys.argv[1]); node_pubs = json.loads(sys.argv[2])
navros.init()
node = navros.create_node("probe2")
subs = {t: node.create_subscription(ty, t, lambda m: None, qos_depth=10) for t, ty in topics.items()}
ok = navros.spin_until(node, lambda: all(subs[t].get_publisher_count() > 0 for t in node_pubs), 15.0)
print("matched" if ok else "unmatched: " + str([t for t in node_pubs if subs[t].get_publisher_count() == 0]), flush=True)
navros.shutdown()
sys.exit(0 if ok else 1)
"""


@nk.reaped
def _shutdown_case(when, records):
    import json
    node_proc = fk.start_node()
    navros.init()
    stream = threading.Event()
    th = None
    extra = {}
    try:
        node = navros.create_node("probe")
        col = nk.Collector(node, {"/nav/corrected": nk.OUTPUTS["/nav/corrected"], "/diagnostics": nk.OUTPUTS["/diagnostics"]}, depth=1000)
        pub = node.create_publisher(nk.INPUTS["ins"][0], "/ins/solution", qos_depth=1000)
        t_spawn = time.monotonic()
        assert navros.spin_until(node, lambda: pub.get_subscription_count() > 0, 15.0), node_proc.output()
        extra["matched_after_s"] = time.monotonic() - t_spawn
        if when == "streaming":
            ins = [nk.ins_msg(r) for r in records if r["kind"] == "ins"]
            sent = [0]

            def run():
                # 1 kHz (a 100 Hz log at 10×) until the node is gone
                t0 = time.monotonic()
                for i, m in enumerate(ins):
                    if not stream.is_set() and i > 0:
                        break
                    due = t0 + i * 1e-3
                    while time.monotonic() < due:
                        pass
                    pub.publish(m)
                    sent[0] += 1

            stream.set()
            th = threading.Thread(target=run, daemon=True)
            th.start()
            assert navros.spin_until(node, lambda: col.count("/nav/corrected") >= 2000, 15.0), node_proc.output()[-2000:]
            c0, w0 = col.msgs["/nav/corrected"][0][0], col.msgs["/nav/corrected"][-1][0]
            extra["rate_hz"] = (col.count("/nav/corrected") - 1) / (w0 - c0)
        elif when == "after_probe":
            env = dict(os.environ, PYTHONPATH=os.path.join(nk.ROOT, "scripts"))
            node_pubs = ["/nav/corrected", "/nav/odometry", "/nav/error_estimate", "/diagnostics", "/rosout",
                         "/nav_correction_node/parameter_result"]
            p = subprocess.run([sys.executable, "-c", PROBE_SCRIPT, json.dumps(PROBE_TOPICS), json.dumps(node_pubs)], env=env,
                               capture_output=True, text=True, timeout=30)
            extra["probe"] = (p.returncode, p.stdout.strip(), p.stderr[-500:])
            # the node has run through at least one more loop turn since the probe left
            n = col.count("/diagnostics")
            assert navros.spin_until(node, lambda: col.count("/diagnostics") > n, 3.0)
        else:
            assert navros.spin_until(node, lambda: col.count("/diagnostics") > 0, 5.0), node_proc.output()
        stop_s = node_proc.stop(timeout_s=5.0)
        stream.clear()
        if th is not None:
            th.join(5)
            extra["streamed"] = sent[0]
    finally:
        stream.clear()
        navros.shutdown()
    return dict(stop_s=stop_s, rc=node_proc.proc.returncode, log=node_proc.output(), **extra)


@pytest.mark.parametrize("when", ["start", "streaming", "after_probe"])
def test_sigint_exits_within_1s(when):
    rec = fk.flight(30.0, BIG) if when == "streaming" else ()
    r = run_in_netns(_shutdown_case, when, rec, timeout_s=60)
    print(f"\nSIGINT ({when}): exit after {r['stop_s'] * 1e3:.0f} ms, rc {r['rc']}"
          + (f"; INS streaming at {r['rate_hz']:.0f} Hz of corrected output, {r['streamed']} sent" if when == "streaming" else "")
          + (f"; probe: {r['probe'][:2]}" if when == "after_probe" else ""))
    if when == "after_probe":
        assert r["probe"][0] == 0, r["probe"]
    if when == "streaming":
        assert 700 < r["rate_hz"] < 1300, r["rate_hz"]
    assert r["rc"] == 0, r["log"][-2000:]
    assert "shutting down" in r["log"]
    # issue 23: RustDDS's endpoint drops once logged ~30 "Cannot remove Reader/Writer GUID" errors here
    teardown = r["log"][r["log"].index("shutting down"):]
    assert "[ERROR]" not in teardown, teardown[-2000:]
    assert r["stop_s"] < 1.0, f"SIGINT exit took {r['stop_s']:.3f} s\n{r['log'][-2000:]}"


# ------------------------------------------------------------------------------------------------
# 13. the INS stream stops
@nk.reaped
def _ins_stops_case(records):
    node_proc = fk.start_node(diag_period_s=None)  # the default: 1 Hz of wall clock
    navros.init()
    try:
        node = navros.create_node("probe")
        col = nk.Collector(node, {"/diagnostics": nk.OUTPUTS["/diagnostics"]})
        player = nk.Player(node, depth=fk.FLY_DEPTH, kinds=fk.FLY_KINDS)
        assert player.wait_matched(node, col), node_proc.output()
        player.play(node, records, 5.0, t_to=10.0)
        t_stop = time.time()  # the clock of the reports' stamps (use_sim_time false)
        navros.spin_until(node, lambda: sum(nk.stamp_of(m) >= t_stop + 3.0 for _, m in col.msgs["/diagnostics"]) >= 3, 10.0)
        alive = node_proc.alive()
        node_proc.stop()
    finally:
        navros.shutdown()
    diags = fk.summarise(col)["diag"]
    return dict(t_stop=t_stop, diag=diags, alive=alive, log=node_proc.output())


def test_ins_stopping_turns_the_filter_status_to_error():
    rec = fk.flight(10.5, BIG)
    r = run_in_netns(_ins_stops_case, rec, timeout_s=60)
    after = [(w - r["t_stop"], d) for w, d in r["diag"] if w >= r["t_stop"] + 3.0]
    walls = [w for w, _ in r["diag"] if w >= r["t_stop"]]
    gaps = [b - a for a, b in zip(walls, walls[1:])]
    first_err = min((w - r["t_stop"] for w, d in r["diag"] if w >= r["t_stop"] and d["filter"][0] == fk.ERROR), default=float("nan"))
    print(f"\nINS stopped: filter ERROR from {first_err:.2f} s after the last INS; reports every "
          f"{', '.join(f'{g:.3f}' for g in gaps)} s; e.g. {after[0][1]['filter'][1]!r} / input: {after[0][1]['input /ins/solution'][1]!r}"
          if after else "\nINS stopped: no report 3 s after")
    assert r["alive"] and len(after) >= 3, r["diag"][-3:]
    for dt, d in after:
        assert d["filter"][0] == fk.ERROR and "no INS" in d["filter"][1], (dt, d["filter"])
        assert d["input /ins/solution"][0] == fk.ERROR, (dt, d["input /ins/solution"])
    assert all(0.8 < g < 1.2 for g in gaps), gaps


# ------------------------------------------------------------------------------------------------
# 14. platform_sim + node at 20× under CPU load
# The busy loop is a child process bounded by its own deadline (and terminated in `finally`):
# not a multiprocessing.Process, which the hermetic child (itself a daemonic multiprocessing
# process) may not start. Pinned to the first CPU of the affinity set.
BUSY = r"""
import os, sys, time
try:
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
except (AttributeError, OSError):
    pass
deadline = time.monotonic() + float(sys.argv[1])
while time.monotonic() < deadline:
    pass
"""


@nk.reaped
def _loaded_case(duration_s, rate_factor):
    demo = os.path.join(nk.ROOT, "config", "demo.yaml")
    desc = {"launch": [
        {"node": {"executable": nk.binary("nav_correction_node"), "name": "nav_correction_node", "parameters": [demo]}},
        {"node": {"executable": nk.binary("platform_sim"), "name": "platform_sim",
                  "parameters": [demo, {"duration_s": duration_s, "rate_factor": rate_factor}]}},
    ]}
    budget = duration_s / rate_factor + 30.0
    busy = subprocess.Popen([sys.executable, "-c", BUSY, str(budget)])
    logf = tempfile.NamedTemporaryFile("w+", suffix=".launch.log", delete=False)
    h = None
    navros.init()
    try:
        node = navros.create_node("judge")
        col = nk.Collector(node, {"/diagnostics": nk.OUTPUTS["/diagnostics"]}, depth=100)
        h = nk.launch_staged(desc, node, col.subs, out=logf)
        t0 = time.monotonic()
        navros.spin_until(node, lambda: h.returncodes.get("platform_sim") is not None, budget)
        wall = time.monotonic() - t0
        n = col.count("/diagnostics")
        navros.spin_until(node, lambda: col.count("/diagnostics") >= n + 2, 4.0)
        busy_alive = busy.poll() is None
        h.stop()
    finally:
        busy.terminate()
        busy.wait(5)
        if h is not None and h.running():
            h.stop()
        navros.shutdown()
    logf.seek(0)
    log = logf.read()
    d = col.last("/diagnostics")
    return dict(wall=wall, log=log, codes=h.returncodes, busy_alive=busy_alive,
                ins=nk.diag_values(d, "input /ins/solution") if d else None, filt=nk.diag_values(d, "filter") if d else None)


def test_end_to_end_at_20x_with_a_busy_core_loses_no_ins():
    duration_s, rate_factor = 200.0, 20.0
    r = run_in_netns(_loaded_case, duration_s, rate_factor, timeout_s=150)
    m = re.search(r"sent ins (\d+)", r["log"])
    print(f"\nmanoeuvres {duration_s:.0f} s at {rate_factor:.0f}× with a core busy: {r['wall']:.1f} s wall; sim sent "
          f"{m.group(1) if m else '?'} INS, node received {r['ins'] and r['ins']['received']}, lost {r['ins'] and r['ins']['lost']}, "
          f"late {r['ins'] and r['ins']['late']}; filter late {r['filt'] and r['filt']['late']}, INS→corrected p99 "
          f"{r['filt'] and r['filt']['ins_to_corrected_p99_us']} µs, max {r['filt'] and r['filt']['ins_to_corrected_max_us']} µs")
    assert r["codes"].get("platform_sim") == 0 and m, r["log"][-3000:]
    assert r["busy_alive"], "the busy loop ended before the sim did"
    assert r["ins"] is not None, r["log"][-3000:]
    assert int(r["ins"]["received"]) == int(m.group(1)), (r["ins"], m.group(0))
    assert r["ins"]["lost"] == "0", r["ins"]


# ------------------------------------------------------------------------------------------------
# 15. GNSS stamped 5 s ahead of the INS, then honest (issue 23, item 2)
def test_gnss_stamped_ahead_of_the_ins_is_held_out_and_the_honest_samples_after_it_are_fused():
    """A peer's GNSS clock runs 5 s ahead for 2 s (t in [10, 12): 10 samples at 5 Hz), honest
    again until 25 s, then ahead again to the end. The offset samples are held out as clock-ahead
    (counted on the aid and the filter, one log line per run), the honest ones in between are all
    fused — none dropped as a duplicate of the stamps the offset ones carried — and at the end,
    with the clock ahead again, the aid's status is WARN and says so."""
    # 5 Hz: before, the 10 offset samples' stamps were still in the duplicate memory (32 stamps)
    # when the honest samples of those times came, and these were dropped as duplicates
    rec = fk.flight(30.0, {**BIG, "sensors": {"gnss_velocity": {"rate_hz": 5.0}}})
    truth, ins = fk.truth_and_ins(rec)
    ahead = [(10.0, 12.0), (25.0, 1e9)]
    is_ahead = lambda t: any(a <= t < b - 1e-6 for a, b in ahead)  # noqa: E731

    def edit(r):
        if r["kind"] == "gnss_velocity" and is_ahead(r["stamp_s"]):
            r = fk.with_stamp(r, r["stamp_s"] + 5.0)
        return [(r["kind"], r)]

    r = run_in_netns(fk.fly, rec, RATE, edit=edit, timeout_s=90)
    assert r["got_last"] and r["alive"], r["log"][-2000:]
    last = fk.last_diag(r)
    aid_level, aid_msg, aid = last["aid gnss_velocity"]
    filt_level, filt_msg, filt = last["filter"]
    n_ahead = len([g for g in _gnss_in(rec, -1, 1e9) if is_ahead(g["stamp_s"])])
    honest = [g["stamp_s"] for g in _gnss_in(rec, 12.0, 25.0)]
    fused_honest = {fk.key(t) for _, t, s, acc, *_ in r["est"] if s == "gnss_velocity" and acc and 12.0 <= t < 25.0}
    said = r["log"].count("its clock runs ahead of the INS's")
    back = r["log"].count("stamps back on the INS time base")
    w = fk.window(fk.errors(r["cor"], truth, ins), 12.0, 25.0)
    print(f"\nGNSS stamped 5 s ahead in [10, 12) s and from 25 s, honest between: held out {aid['clock_ahead']} of {n_ahead} "
          f"as clock ahead (filter clock_ahead {filt['clock_ahead']}), duplicates {aid['duplicate']}, fused {aid['fused']} of "
          f"{aid['received']} received; honest samples in [12, 25) fused {len(fused_honest)}/{len(honest)}; corrected RMS there "
          f"{w['cor']:.4f} m/s (raw {w['raw']:.4f}); log lines: {said} 'clock ahead', {back} 'back on the time base'; "
          f"last /diagnostics: aid level {aid_level} {aid_msg!r} (clock_ahead_run {aid['clock_ahead_run']}, last_rejection "
          f"{aid['last_rejection']!r}); filter level {filt_level} {filt_msg!r}")
    assert int(aid["clock_ahead"]) == n_ahead and int(filt["clock_ahead"]) == n_ahead, (aid, filt)
    assert aid["duplicate"] == "0" and filt["duplicates"] == "0", (aid, filt)
    assert fused_honest == {fk.key(t) for t in honest}, sorted(set(map(fk.key, honest)) - fused_honest)[:5]
    assert said == 2 and back == 1, r["log"][-3000:]
    assert aid_level == fk.WARN and "held out" in aid_msg and "clock ahead" in aid_msg, (aid_level, aid_msg)
    assert filt_level >= fk.WARN and "stamped ahead of the INS time base" in filt_msg, (filt_level, filt_msg)
    assert w["n"] > 1000 and w["cor"] < 0.1, w
