"""QoS (issue 19) that meets real ROS 2 publishers and subscribers, and a mismatch that is never
silent. Every peer here is real ROS 2 Jazzy rclpy (Fast DDS) with the QoS profiles a ROS user
has: `qos_profile_sensor_data` (best effort, keep-last 5: what most IMU/GNSS drivers publish
with), the reliable default, transient-local subscribers. Each case runs in its own network
namespace (`run_in_netns`); the rclpy calls are made in that forked child only.
"""

from __future__ import annotations

import math
import os
import time

import pytest

from navros.hermetic import run_in_netns
import faultkit
import judges
import nodekit as nk

pytestmark = pytest.mark.real_rclpy

# a visible INS error, so "corrected" is a claim that can fail
ERRORS = nk.BIG_ERRORS
FLIGHT_S = 30.0
RATE = 5.0


# ------------------------------------------------------------------------------------------------
# in the child: plain rclpy

def _rclpy():
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    if not rclpy.ok():
        rclpy.init()
    return rclpy


def _profile(kind: str, depth: int | None = None):
    """rclpy's profile of that name; `depth` replaces its history depth (a judge that takes one
    callback per spin_once from several subscriptions needs room for a burst)."""
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data)
    if depth is not None:
        p = _profile(kind)
        p.depth = depth
        return p
    if kind == "sensor_data":
        return qos_profile_sensor_data
    if kind == "reliable":
        return QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                          history=HistoryPolicy.KEEP_LAST)
    if kind == "transient_local":
        return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                          history=HistoryPolicy.KEEP_LAST)
    raise ValueError(kind)


def _spin_until(rclpy, node, cond, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        rclpy.spin_once(node, timeout_sec=0.02)
    return cond()


def _diag(msgs, name: str):
    """The last `<node>: name` status in the collected arrays: (level, message, values)."""
    for arr in reversed(msgs):
        d = judges.diag_summary(arr)
        if name in d:
            return d[name]
    return None


def _fly(records, pub_qos: str, params: list) -> dict:
    """A fresh node; INS + GNSS velocity published from `records` with `pub_qos`; what came back."""
    rclpy = _rclpy()
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import TwistWithCovarianceStamped
    from nav_correction_msgs.msg import CorrectedNavigation, InsSolution
    node_proc = nk.NodeProcess("nav_correction_node", ["-p", "diagnostics_period_s:=0.5", *params])
    node = rclpy.create_node(f"peer_{pub_qos}")
    q = _profile(pub_qos)
    ins_pub = node.create_publisher(InsSolution, "/ins/solution", q)
    gnss_pub = node.create_publisher(TwistWithCovarianceStamped, "/gnss/velocity", q)
    got = {"cor": [], "diag": []}
    node.create_subscription(CorrectedNavigation, "/nav/corrected", lambda m: got["cor"].append(m), _profile("reliable"))
    node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: got["diag"].append(m), _profile("reliable"))
    try:
        matched = _spin_until(rclpy, node, lambda: ins_pub.get_subscription_count() > 0 and gnss_pub.get_subscription_count() > 0
                              and len(got["diag"]) > 0, 20.0)
        sent = {"ins": 0, "gnss": 0}
        t0 = time.monotonic()
        first = None
        for r in records:
            k = r["kind"]
            if k not in ("ins", "gnss_velocity"):
                continue
            t = r.get("available_s", r.get("t_s", r.get("stamp_s")))
            first = t if first is None else first
            due = t0 + (t - first) / RATE
            while time.monotonic() < due:
                rclpy.spin_once(node, timeout_sec=min(0.005, max(0.0, due - time.monotonic())))
            if k == "ins":
                ins_pub.publish(nk.ins_msg(r))
                sent["ins"] += 1
            else:
                gnss_pub.publish(nk.gnss_msg(r))
                sent["gnss"] += 1
        n_diag = len(got["diag"])
        _spin_until(rclpy, node, lambda: len(got["diag"]) >= n_diag + 2, 5.0)
        res = {
            "matched": matched,
            "sent": sent,
            "cor": [(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, m.velocity.x, m.velocity.y) for m in got["cor"]],
            "qos": _diag(got["diag"], "qos"),
        }
    finally:
        node.destroy_node()
    node_proc.stop()
    res["log"] = node_proc.output()
    return res


def _rms(cor, records, settle_s: float = 10.0):
    truth, ins = judges.truth_and_ins(records)
    raw = err = 0.0
    n = 0
    for t, vx, vy in cor:
        k = faultkit.key(t)
        if t < settle_s or k not in truth or k not in ins:
            continue
        tv, iv = truth[k], ins[k]
        raw += (iv[0] - tv[0]) ** 2 + (iv[1] - tv[1]) ** 2
        err += (vx - tv[0]) ** 2 + (vy - tv[1]) ** 2
        n += 1
    return (math.sqrt(raw / (2 * n)) if n else float("nan")), (math.sqrt(err / (2 * n)) if n else float("nan")), n


@nk.reaped
def _sensor_data_and_reliable_case(records):
    return {q: _fly(records, q, []) for q in ("sensor_data", "reliable")}


def test_sensor_data_qos_publishers_are_fused_as_reliable_ones_are():
    """The default readers are best effort: a `qos_profile_sensor_data` INS and GNSS driver is
    fused, and as well as a reliable one in the same run."""
    records = faultkit.flight(FLIGHT_S, ERRORS)
    r = run_in_netns(_sensor_data_and_reliable_case, records, timeout_s=150)
    line = {}
    for q in ("sensor_data", "reliable"):
        res = r[q]
        assert res["matched"], f"{q}: the node's readers never matched:\n{res['log'][-3000:]}"
        raw, cor, n = _rms(res["cor"], records)
        line[q] = (len(res["cor"]), res["sent"]["ins"], raw, cor, n)
        print(f"\n[{q}] corrected {len(res['cor'])}/{res['sent']['ins']} INS, GNSS sent {res['sent']['gnss']}; "
              f"horizontal velocity RMS after 10 s: raw {raw:.4f} → corrected {cor:.4f} m/s over {n}")
        # every INS sample comes back corrected (loopback, 500 Hz at 5×: none may be lost)
        assert len(res["cor"]) == res["sent"]["ins"], f"{q}: {len(res['cor'])} of {res['sent']['ins']} corrected"
        assert n > 0.6 * res["sent"]["ins"]
        assert raw > 0.3 and cor < 0.05 and cor < raw / 10, f"{q}: raw {raw} corrected {cor}"
        lv, msg, vals = res["qos"]
        assert lv == 0 and vals["incompatible_total"] == "0", (q, msg, vals)
        # a sensor-data publisher is served by the best-effort companion, a reliable one by the reliable reader
        served = {k: v for k, v in vals.items() if k.endswith("best_effort_publishers")}
        want = {"/ins/solution best_effort_publishers": "1", "/gnss/velocity best_effort_publishers": "1"} if q == "sensor_data" else {}
        assert served == want, (q, vals)
    # the same flight through either QoS: the same estimate within what timing can change
    assert abs(line["sensor_data"][3] - line["reliable"][3]) < 0.01, line


@nk.reaped
def _reliable_override_case(records):
    # the override from a parameter file (the other tests give theirs with -p)
    import tempfile
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as f:
        f.write("nav_correction_node:\n  ros__parameters:\n    qos_overrides:\n      /ins/solution:\n"
                "        subscription:\n          reliability: reliable\n")
    return _fly(records[: len(records) // 6], "sensor_data", ["--params-file", f.name])


def test_a_sensor_data_publisher_that_cannot_match_is_reported_with_the_fixing_parameter():
    """With a reliable INS reader (an override), a best-effort INS publisher cannot match: the node
    says so in /diagnostics and its log — topic, both QoS, the parameter that fixes it — and its
    filter status is not healthy."""
    records = faultkit.flight(FLIGHT_S, ERRORS)
    r = run_in_netns(_reliable_override_case, records, timeout_s=90)
    assert len(r["cor"]) == 0, "a best-effort writer must not match a reliable reader"
    assert r["qos"] is not None, r["log"][-3000:]
    lv, msg, vals = r["qos"]
    print(f"\n/diagnostics qos [{lv}]: {msg}")
    assert lv == 1, (lv, msg)
    for want in ("/ins/solution", "offers best_effort/volatile but", "reliable/volatile/keep_last(1000)",
                 "qos_overrides./ins/solution.subscription.reliability:=best_effort"):
        assert want in msg, f"{want!r} not in {msg!r}"
    assert int(vals["incompatible_now"]) >= 1
    # the log says it once, in the same words
    warn = [ln for ln in r["log"].splitlines() if "WARN" in ln and "incompatible reliability" in ln]
    assert warn and "/ins/solution" in warn[0], r["log"][-3000:]
    # the GNSS velocity publisher (default best-effort reader) matched: only the INS is reported
    assert "/gnss/velocity" not in msg


@nk.reaped
def _output_subscribers_case(records, params):
    rclpy = _rclpy()
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_correction_msgs.msg import CorrectedNavigation, InsSolution
    node_proc = nk.NodeProcess("nav_correction_node", ["-p", "diagnostics_period_s:=0.5", *params])
    node = rclpy.create_node("judge")
    got = {"latched": [], "sensor": [], "diag": []}
    node.create_subscription(CorrectedNavigation, "/nav/corrected", lambda m: got["latched"].append(m), _profile("transient_local", 1000))
    node.create_subscription(CorrectedNavigation, "/nav/corrected", lambda m: got["sensor"].append(m), _profile("sensor_data", 1000))
    node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: got["diag"].append(m), _profile("reliable"))
    ins_pub = node.create_publisher(InsSolution, "/ins/solution", _profile("reliable"))
    try:
        _spin_until(rclpy, node, lambda: ins_pub.get_subscription_count() > 0 and got["diag"], 20.0)
        ins = [r for r in records if r["kind"] == "ins"][:300]
        for r in ins:
            ins_pub.publish(nk.ins_msg(r))
            rclpy.spin_once(node, timeout_sec=0.002)
        n = len(got["diag"])
        _spin_until(rclpy, node, lambda: len(got["diag"]) >= n + 2 and len(got["sensor"]) >= len(ins), 5.0)
        return {"sent": len(ins), "latched": len(got["latched"]), "sensor": len(got["sensor"]), "qos": _diag(got["diag"], "qos")}
    finally:
        node.destroy_node()


def test_a_transient_local_subscriber_of_an_output_is_reported_and_the_override_serves_it():
    """Outputs are reliable + volatile: a sensor-data subscriber receives them; a transient-local
    one cannot match and is reported (publisher side) until
    `qos_overrides./nav/corrected.publisher.durability: transient_local` serves it."""
    records = faultkit.flight(10.0, ERRORS)
    r = run_in_netns(_output_subscribers_case, records, [], timeout_s=60)
    print(f"\ndefault: sensor-data subscriber {r['sensor']}/{r['sent']}, transient-local {r['latched']}; qos {r['qos']}")
    assert r["sensor"] == r["sent"] and r["latched"] == 0
    lv, msg, _ = r["qos"]
    assert lv == 1 and "/nav/corrected" in msg and "transient_local" in msg, msg
    assert "qos_overrides./nav/corrected.publisher.durability:=transient_local" in msg, msg
    fixed = run_in_netns(_output_subscribers_case, records, ["-p", "qos_overrides./nav/corrected.publisher.durability:=transient_local"],
                         timeout_s=60)
    print(f"override: sensor-data {fixed['sensor']}/{fixed['sent']}, transient-local {fixed['latched']}; qos {fixed['qos'][1]}")
    assert fixed["latched"] == fixed["sent"] and fixed["sensor"] == fixed["sent"]
    assert fixed["qos"][0] == 0, fixed["qos"]


def test_a_bad_qos_override_is_refused_at_start_naming_the_parameter(tmp_path):
    """Unknown topic, policy or value: exit code 2 and the key path (no DDS needed: it fails first)."""
    import subprocess
    exe = nk.binary("nav_correction_node")
    cases = [
        ("qos_overrides./imu.subscription.depth:=5", "qos_overrides./imu.subscription"),
        ("qos_overrides./ins/solution.subscription.reliabilty:=reliable", "reliabilty"),
        ("qos_overrides./ins/solution.subscription.reliability:=sometimes", "sometimes"),
        ("qos_overrides./ins/solution.subscription.depth:=0", "qos_overrides./ins/solution.subscription.depth"),
        ("qos_overrides./nav/corrected.subscription.depth:=5", "qos_overrides./nav/corrected.subscription"),
    ]
    f = tmp_path / "p.yaml"
    f.write_text("nav_correction_node:\n  ros__parameters:\n    qos_overrides:\n      /ins/solution:\n        subscription:\n"
                 "          history: keep_everything\n")
    runs = [["-p", p] for p, _ in cases] + [["--params-file", str(f)]]
    wants = [w for _, w in cases] + ["keep_everything"]
    for args, want in zip(runs, wants):
        p = subprocess.run([exe, "--ros-args", *args], capture_output=True, text=True, timeout=20,
                           env={**os.environ, "ROS_DOMAIN_ID": "117"})
        out = p.stdout + p.stderr
        assert p.returncode == 2, (args, p.returncode, out)
        assert want in out, (args, out)
