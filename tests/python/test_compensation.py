"""The compact compensation of the systematic drift (§3.2, issue 10) over real DDS.

The `vibration` scenario (harmonic moments on the platform, systematic drift ε* ≈ 7.8e-8 rad/s by
(3.2.6); no other INS error) is simulated once (`navc simulate`), run offline through the pipeline
(`navc replay`), and played into `nav_correction_node` (every record kind of the log: INS,
precession angles, GNSS velocity, DISS) in its own network namespace, with the same settings: no
external velocity fused (GNSS velocity and DISS disabled), no autonomous mode, so the only
correction is the compensation (`filter.compensation`, `apply: output`) with the formation's gyro
constants set to the scenario's. The node's /nav/corrected must equal the replay's "corrected"
records at every INS stamp, and the compensation must have moved the output away from the raw INS
by the drift's Schuler response R·ε*·(t − sin ω₀t/ω₀) per axis (≈ g·ε*·t³/6).

The log runs at 50 Hz (INS and pick-offs; the differentiator needs ≥ 2 × 5 Hz; at 20 Hz it removes
only ~76 % of the path error against ~95 % at 50 Hz and 100 Hz) for 300 s, played at 12.5× real
time (~24 s wall).

Node and replay differ only by arrival order: the node reads /ins/solution and
/gyro/precession_angles as they come (log order: INS, then the pick-off of the same stamp). DDS
orders samples per writer, never across topics: a pick-off sample the node's reader receives late
(a lost datagram repaired on the next heartbeat, a reader matched after the writer) or that the
node's unbiased select takes after the INS behind it is behind the INS in the node, and an output
already published cannot wait for it. Pick-offs *ahead* of the INS do not matter: the pipeline
holds them until the INS reaches their stamps (issue 12; offline, byte-identical outputs for any
lead: `regression::precession_angles_ahead_of_the_ins_give_the_log_order_output`). So the
player sends each pick-off sample LEAD_S of log time before the INS of its stamp, as a pick-off
device with a shorter latency than the INS would, and the node must then equal the replay of the
log order at every stamp whatever the delivery delays below LEAD_S. The arrival skew left, in
samples, is printed.
"""

from __future__ import annotations

import json
import math
import os
import gc
import subprocess
import tempfile
import time

import yaml

import pytest

import navros
from navros.hermetic import run_in_netns
import faultkit as fk
import nodekit as nk

pytestmark = pytest.mark.real_rclpy

EARTH_RADIUS_M = 6371000.0      # the scenario's earth_radius_m (and the pipeline's)
GRAVITY_MPS2 = 9.81
EPS_STAR_RPS = 7.8125e-8        # (3.2.6) with the scenario's moments and gyros (simulated: 7.835e-8)
MAX_POS_DIFF_M = 1e-6           # node vs replay; the measured is ~1.6e-9 (rounding)
MAX_VEL_DIFF_MPS = 1e-7          # the measured is ~1.3e-10
DURATION_S = 300.0
LOG_RATE_HZ = 50.0
LEAD_S = 1.0                    # log time the pick-offs are sent ahead of the INS (50 samples; 80 ms wall at PLAY_RATE)
PLAY_RATE = 12.5                # × real time: 50 Hz INS + 50 Hz pick-offs + 5 Hz GNSS + 10 Hz DISS → 1.4 kHz
SCENARIO = os.path.join(nk.ROOT, "config", "scenarios", "vibration.yaml")

# the pipeline's settings (keys of PipelineConfig = the node's `filter.` keys)
FILTER = {
    "gnss_velocity": {"enabled": False},
    "diss": {"enabled": False},
    "autonomous": {"enabled": False,
                   "formation": {"gyro": {"inertia_kgm2": 1.0e-3, "angular_momentum": 2.0, "damping": 0.05}}},
    "compensation": {"enabled": True},
}

KINDS = ("ins", "precession", "gnss_velocity", "diss")   # the player's publishers, in this order


def _key(t: float) -> float:
    return round(t, 4)


def _pickoffs_ahead(records, lead_s: float):
    """The played records with every precession record made available `lead_s` before its stamp
    (the player schedules on availability): the rest keeps the log's order."""
    moved = [dict(r, available_s=r["t_s"] - lead_s) if r["kind"] == "precession" else r for r in records if r["kind"] in KINDS]
    return sorted(moved, key=nk.available_s)


@nk.reaped
def _play_into_node(records, node_params: str, rate_factor: float) -> dict:
    """Start the node with `node_params`, play every record of KINDS at `rate_factor`, collect
    /nav/corrected until the corrected output of the last INS arrived. Returns plain data."""
    node_proc = nk.NodeProcess("nav_correction_node", ["--params-file", node_params])
    navros.init()
    try:
        probe = navros.create_node("probe")
        col = nk.Collector(probe, {"/nav/corrected": nk.OUTPUTS["/nav/corrected"]}, depth=5000)
        player = nk.Player(probe, depth=5000, kinds=KINDS)
        assert player.wait_matched(probe, col), "node's endpoints never matched:\n" + node_proc.output()
        t0 = time.monotonic()
        sent = player.play(probe, records, rate_factor)
        play_wall = time.monotonic() - t0
        tm = nk.time_msg([r for r in records if r["kind"] == "ins"][-1]["t_s"])
        cor = col.msgs["/nav/corrected"]
        got_last = navros.spin_until(probe, lambda: bool(cor) and (cor[-1][1].header.stamp.sec, cor[-1][1].header.stamp.nanosec)
                                     == (tm.sec, tm.nanosec), 10.0)
        navros.spin_until(probe, lambda: False, 0.3)     # anything after the last (there should be nothing)
        alive = node_proc.alive()
        node_proc.stop()
    finally:
        navros.shutdown()
    rows = [(nk.stamp_of(m), m.latitude, m.longitude, m.velocity.x, m.velocity.y, m.velocity.z, m.mode) for _, m in cor]
    return dict(cor=rows, sent=sent, play_wall=play_wall, got_last=got_last, alive=alive, rc=node_proc.proc.returncode,
                log=node_proc.output())


def _horizontal_m(lat_a, lon_a, lat_b, lon_b):
    """(north, east) distance of a from b, m."""
    return (lat_a - lat_b) * EARTH_RADIUS_M, (lon_a - lon_b) * EARTH_RADIUS_M * math.cos(lat_b)


def test_vibration_compensation_over_dds_matches_navc_replay():
    t_start = time.monotonic()
    fk.wait_for_binaries(("navc", "nav_correction_node"))
    navc = nk.binary("navc")
    d = tempfile.mkdtemp(prefix="navc-compensation-")
    log, out, replay_params = (os.path.join(d, n) for n in ("vibration.jsonl", "replay.jsonl", "pipeline.yaml"))
    subprocess.run([navc, "simulate", "--scenario", SCENARIO, "--duration", str(DURATION_S), "--rate", str(LOG_RATE_HZ),
                    "--out", log], check=True, capture_output=True)
    with open(replay_params, "w", encoding="utf-8") as f:
        yaml.safe_dump(FILTER, f)
    rp = subprocess.run([navc, "replay", "--log", log, "--params", replay_params, "--out", out], check=True, capture_output=True,
                        text=True)
    node_params = fk.params_file({"qos_depth": 5000, "filter": FILTER})

    records = nk.read_log(log)
    ins = {_key(r["t_s"]): r for r in records if r["kind"] == "ins"}
    truth = {_key(r["nav"]["t_s"]): r["nav"] for r in records if r["kind"] == "truth"}
    with open(out, encoding="utf-8") as f:
        rep_rows = [json.loads(line) for line in f]
    rep = {_key(r["t_s"]): r for r in rep_rows if r["kind"] == "corrected"}
    assert len(ins) == round(DURATION_S * LOG_RATE_HZ) and set(rep) == set(ins), (len(ins), len(rep))
    assert {r["kind"] for r in rep_rows} <= {"corrected", "estimate", "mode"}, {r["kind"] for r in rep_rows}

    # --- the compensation did something (replay): corrected − raw INS grows like t³, and it is
    # the INS's own (vibration-made) error that goes away
    def effect(t):
        c, i, tr = rep[t], ins[t], truth[t]
        moved = math.hypot(*_horizontal_m(c["lat_rad"], c["lon_rad"], i["lat_rad"], i["lon_rad"]))
        raw_err = math.hypot(*_horizontal_m(i["lat_rad"], i["lon_rad"], tr["lat_rad"], tr["lon_rad"]))
        cor_err = math.hypot(*_horizontal_m(c["lat_rad"], c["lon_rad"], tr["lat_rad"], tr["lon_rad"]))
        return moved, raw_err, cor_err

    stamps = sorted(ins)
    checkpoints = [stamps[min(len(stamps) - 1, int(round(tc * LOG_RATE_HZ)) - 1)] for tc in (60.0, 120.0, 300.0, 600.0)
                   if tc <= DURATION_S]
    print()
    for t in checkpoints:
        moved, raw_err, cor_err = effect(t)
        print(f"replay at {t:6.1f} s: compensation moved the position {moved:8.3f} m from the raw INS; position error vs truth: "
              f"raw INS {raw_err:8.3f} m, corrected {cor_err:7.3f} m")
    moved = [effect(t)[0] for t in checkpoints]
    assert all(b > 4.0 * a for a, b in zip(moved, moved[1:])), moved     # t³ growth (120/60 → 8×, 300/120 → 15.6×, 600/300 → 8×)
    moved_end, raw_end, cor_end = effect(stamps[-1])
    # the closed form on both axes: √2·R·ε*·(t − sin ω₀t/ω₀) (4.83 m at 300 s, 38 m at 600 s)
    w0 = math.sqrt(GRAVITY_MPS2 / EARTH_RADIUS_M)
    expected = math.sqrt(2.0) * EARTH_RADIUS_M * EPS_STAR_RPS * (stamps[-1] - math.sin(w0 * stamps[-1]) / w0)
    print(f"closed form (3.2.6) path error at {stamps[-1]:.0f} s: {expected:.3f} m; compensation moved {moved_end:.3f} m "
          f"({100 * moved_end / expected:.1f} %), left {cor_end:.3f} m of the raw INS's {raw_end:.3f} m")
    assert 0.8 * expected < moved_end < 1.1 * expected, (moved_end, expected)
    assert cor_end < 0.1 * raw_end, (cor_end, raw_end)

    # --- the same log into the node over DDS
    r = run_in_netns(_play_into_node, _pickoffs_ahead(records, LEAD_S), node_params, PLAY_RATE, timeout_s=DURATION_S / PLAY_RATE + 60)
    assert r["alive"] and r["rc"] == 0, r["log"][-3000:]
    n_prec = sum(1 for x in records if x["kind"] == "precession")
    assert r["sent"]["ins"] == len(ins) and r["sent"]["precession"] == n_prec, r["sent"]
    cor = r["cor"]
    node_keys = [_key(c[0]) for c in cor]
    assert r["got_last"], (len(cor), node_keys[-3:])
    # every INS stamp corrected exactly once, in order
    assert len(node_keys) == len(set(node_keys)) == len(ins) and set(node_keys) == set(ins), \
        (len(node_keys), len(set(node_keys)), len(ins), sorted(set(ins) - set(node_keys))[:5])
    assert node_keys == sorted(node_keys)
    assert {c[6] for c in cor} == {"ins_only"}, {c[6] for c in cor}

    # --- node == replay at every stamp
    dn = de = dv = 0.0
    at = {}
    skew = [0, 0]       # the difference in steps of the compensation's response (pick-off samples), min/max
    index = {k: i for i, k in enumerate(stamps)}
    offset = {k: _horizontal_m(rep[k]["lat_rad"], rep[k]["lon_rad"], ins[k]["lat_rad"], ins[k]["lon_rad"])[0] for k in stamps}
    for t, lat, lon, vx, vy, vz, _mode in cor:
        k = _key(t)
        p = rep[k]
        n_m, e_m = _horizontal_m(lat, lon, p["lat_rad"], p["lon_rad"])
        step = offset[k] - offset[stamps[index[k] - 1]]
        if k >= 30.0 and step != 0.0:
            s = round(n_m / step)
            skew = [min(skew[0], s), max(skew[1], s)]
        v = math.sqrt((vx - p["vel_enu_mps"][0]) ** 2 + (vy - p["vel_enu_mps"][1]) ** 2 + (vz - p["vel_enu_mps"][2]) ** 2)
        if abs(n_m) > dn:
            dn, at["n"] = abs(n_m), k
        if abs(e_m) > de:
            de, at["e"] = abs(e_m), k
        if v > dv:
            dv, at["v"] = v, k
    wall = time.monotonic() - t_start
    print(f"node vs navc replay over {len(cor)} stamps: max |Δlat|·R {dn:.3e} m (at {at.get('n')} s), max |Δlon|·R·cos φ "
          f"{de:.3e} m (at {at.get('e')} s), max |Δv| {dv:.3e} m/s (at {at.get('v')} s), i.e. {skew[0]}…{skew[1]} pick-off "
          f"samples of arrival skew after 30 s; compensation at {stamps[-1]:.0f} s: "
          f"{moved_end:.2f} m; play {r['play_wall']:.1f} s wall at {PLAY_RATE:g}×, test {wall:.1f} s wall")
    print(rp.stderr.strip().splitlines()[0])
    assert dn < MAX_POS_DIFF_M and de < MAX_POS_DIFF_M, (dn, de, at, skew)
    assert dv < MAX_VEL_DIFF_MPS, (dv, at, skew)
    # the log's records are ~10⁵ Python objects: free them here, so the tests after this one do
    # not fork a heap this size into their DDS peers (collector GC pauses lose samples)
    del records, ins, truth, rep_rows, rep, r, cor
    gc.collect()


AUTO_DURATION_S = 150.0
AUTO_RATE_HZ = 20.0
AUTO_PLAY_RATE = 10.0           # 20 Hz INS + 20 Hz pick-offs → 400 msg/s
AUTO_MAX_POS_DIFF_M = 1e-5      # offline with nanosecond stamps: 2.8e-8 m; before STAMP_TOL_S, 0.23 m over DDS


def test_autonomous_mode_over_dds_matches_navc_replay():
    """The autonomous mode (`autonomous`: no external velocity, the precession angles only) over
    DDS equals `navc replay` of the same log at every INS stamp, mode included. The node gets its
    stamps as whole nanoseconds and the replay as float seconds; the pipeline takes stamps within
    STAMP_TOL_S as one instant (docs/pipeline.md), so both put the once-per-second autonomous
    update at the same INS sample."""
    fk.wait_for_binaries(("navc", "nav_correction_node"))
    navc = nk.binary("navc")
    d = tempfile.mkdtemp(prefix="navc-autonomous-")
    log, out, replay_params = (os.path.join(d, n) for n in ("autonomous.jsonl", "replay.jsonl", "pipeline.yaml"))
    subprocess.run([navc, "simulate", "--scenario", os.path.join(nk.ROOT, "config", "scenarios", "autonomous.yaml"),
                    "--duration", str(AUTO_DURATION_S), "--rate", str(AUTO_RATE_HZ), "--out", log], check=True, capture_output=True)
    with open(replay_params, "w", encoding="utf-8") as f:
        f.write("{}\n")     # the defaults, as the node's
    subprocess.run([navc, "replay", "--log", log, "--params", replay_params, "--out", out], check=True, capture_output=True)
    records = nk.read_log(log)
    with open(out, encoding="utf-8") as f:
        rep = {_key(r["t_s"]): r for r in map(json.loads, f) if r["kind"] == "corrected"}
    n_ins = sum(1 for r in records if r["kind"] == "ins")
    assert len(rep) == n_ins == round(AUTO_DURATION_S * AUTO_RATE_HZ), (len(rep), n_ins)

    r = run_in_netns(_play_into_node, _pickoffs_ahead(records, LEAD_S), fk.params_file({"qos_depth": 5000}), AUTO_PLAY_RATE,
                     timeout_s=AUTO_DURATION_S / AUTO_PLAY_RATE + 60)
    assert r["alive"] and r["rc"] == 0, r["log"][-3000:]
    cor = r["cor"]
    keys = [_key(c[0]) for c in cor]
    assert r["got_last"] and len(keys) == len(set(keys)) == n_ins and set(keys) == set(rep), (len(keys), n_ins)
    worst = [0.0, 0.0, None]
    modes = set()
    for t, lat, lon, vx, vy, _vz, mode in cor:
        p = rep[_key(t)]
        assert mode == p["mode"], (t, mode, p["mode"])
        modes.add(mode)
        n_m, e_m = _horizontal_m(lat, lon, p["lat_rad"], p["lon_rad"])
        dm, dv = math.hypot(n_m, e_m), math.hypot(vx - p["vel_enu_mps"][0], vy - p["vel_enu_mps"][1])
        if dm > worst[0]:
            worst[0], worst[2] = dm, t
        worst[1] = max(worst[1], dv)
    print(f"\n[rclpy] autonomous {AUTO_DURATION_S:.0f} s at {AUTO_RATE_HZ:.0f} Hz, played at {AUTO_PLAY_RATE:g}× with the "
          f"pick-offs {LEAD_S} s ahead: {len(cor)}/{n_ins} corrected, modes {sorted(modes)}, the same as the replay's at every "
          f"stamp; node vs replay ≤ {worst[0]:.2e} m (at {worst[2]} s), {worst[1]:.2e} m/s")
    assert "autonomous" in modes, modes
    assert worst[0] < AUTO_MAX_POS_DIFF_M and worst[1] < 1e-6, worst
    del records, rep, r, cor
    gc.collect()
