"""Issue 23, items 1 and 5, over DDS with real rclpy: a parameter request is one reconfiguration
and loses no INS at 500 Hz; an estimator switch hands the running estimate over (a burst of
switches against a control node fed the same flight); `~/reset` (std_srvs/Trigger) and a runtime
`filter.gnss_velocity.enabled` switch, with the mode and the error before and after.

Each test runs a control node beside the node it changes, in one network namespace, on the same
inputs from one player: the control is the same flight without requests.
"""

from __future__ import annotations

import os
import subprocess
import tempfile
import time

import pytest

import navros
from navros.hermetic import run_in_netns
from navros.params import parameter_value
import judges
import nodekit as nk

pytestmark = pytest.mark.real_rclpy

NODE = "/nav_correction_node"
# the control node: its own name and output topics, the same inputs
CONTROL = ["-r", "__node:=control", "-r", "/nav/corrected:=/control/corrected", "-r", "/nav/odometry:=/control/odometry",
           "-r", "/nav/error_estimate:=/control/error_estimate", "-r", "/diagnostics:=/control/diagnostics"]


def _log(duration_s: float, rate_hz: float) -> list:
    """A manoeuvres flight from `navc simulate` at `rate_hz` (INS, precession angles, truth)."""
    out = os.path.join(tempfile.mkdtemp(prefix="navc-test-"), "log.jsonl")
    subprocess.run([nk.binary("navc"), "simulate", "--scenario", os.path.join(nk.ROOT, "config", "scenarios", "manoeuvres.yaml"),
                    "--duration", str(duration_s), "--rate", str(rate_hz), "--out", out], check=True, capture_output=True)
    return nk.read_log(out)


def _entries(n: int, estimator: str) -> list:
    """`n` parameters, names repeated (later values win, as rclcpp applies them in order), the last
    one switching the estimator: what a long `ros2 param load` sends."""
    P = navros.get_message("rcl_interfaces/msg/Parameter")
    cycle = [("filter.kalman.q_scale", lambda i: 1.0 + 0.001 * (i % 50)), ("filter.jazwinski.window", lambda i: 20 + i % 30),
             ("filter.adaptive.window", lambda i: 30 + i % 20), ("filter.gnss_velocity.gate.probability", lambda i: 0.9999)]
    out = [P(name=cycle[i % 4][0], value=parameter_value(cycle[i % 4][1](i))) for i in range(n - 1)]
    return out + [P(name="filter.estimator", value=parameter_value(estimator))]


def _clients(node):
    from rcl_interfaces.srv import SetParameters, SetParametersAtomically
    from std_srvs.srv import Trigger
    raw = node._node if hasattr(node, "_node") else node
    return {"set": raw.create_client(SetParameters, f"{NODE}/set_parameters"),
            "atomic": raw.create_client(SetParametersAtomically, f"{NODE}/set_parameters_atomically"),
            "reset": raw.create_client(Trigger, f"{NODE}/reset")}


class Calls:
    """Service calls made from the player's tick without blocking it: each (label, future, sent
    at), and when the player saw it done."""

    def __init__(self, clients):
        self.clients, self.calls = clients, []

    def call(self, service: str, label: str, fill=None):
        req = self.clients[service].srv_type.Request()
        if fill:
            fill(req)
        self.calls.append({"label": label, "fut": self.clients[service].call_async(req), "sent": time.monotonic(), "done": None})

    def poll(self):
        now = time.monotonic()
        for c in self.calls:
            if c["done"] is None and c["fut"].done():
                c["done"] = now

    def all_done(self) -> bool:
        self.poll()
        return all(c["done"] is not None for c in self.calls)


def _wait_services(node, calls: "Calls", nodes) -> None:
    """Every client's service ready within 20 s, else name the ones that are not, with the services
    the probe sees and the node's log."""
    assert navros.spin_until(node, lambda: all(c.service_is_ready() for c in calls.clients.values()), 20.0), \
        ([k for k, c in calls.clients.items() if not c.service_is_ready()], node.get_service_names_and_types(), nodes[0].output()[-1500:])


def _node_pair(extra=()):
    nodes = [nk.NodeProcess("nav_correction_node", ["-p", "diagnostics_period_s:=0.5", *extra]),
             nk.NodeProcess("nav_correction_node", ["-p", "diagnostics_period_s:=0.5", *extra, *CONTROL])]
    return nodes


@nk.reaped
def _big_request_case():
    records = [r for r in _log(8.0, 500.0) if r["kind"] in ("ins", "gnss_velocity")]
    nodes = _node_pair()
    navros.init()
    try:
        node = navros.create_node("request_probe")
        col = nk.Collector(node, {"/nav/corrected": nk.OUTPUTS["/nav/corrected"], "/control/corrected": nk.OUTPUTS["/nav/corrected"],
                                  "/diagnostics": nk.OUTPUTS["/diagnostics"]}, depth=5000)
        player = nk.Player(node, depth=1000, kinds=("ins", "gnss_velocity"))
        calls = Calls(_clients(node))
        _wait_services(node, calls, nodes)
        assert navros.spin_until(node, lambda: all(p.get_subscription_count() >= 2 for p in player.pub.values()), 20.0)
        assert col.matched(node), [n.output() for n in nodes]
        fired = set()

        def tick(t):
            calls.poll()
            if t >= 3.0 and "set" not in fired:
                fired.add("set")
                calls.call("set", "set_parameters", lambda q: setattr(q, "parameters", _entries(600, "jazwinski")))
            if t >= 5.5 and "atomic" not in fired:
                fired.add("atomic")
                calls.call("atomic", "set_parameters_atomically", lambda q: setattr(q, "parameters", _entries(600, "adaptive")))
        sent = player.play(node, records, rate_factor=1.0, on_tick=tick)
        assert navros.spin_until(node, calls.all_done, 10.0), ([(c["label"], c["done"]) for c in calls.calls], nodes[0].output()[-4000:])
        n_ins = sent["ins"]
        # every corrected output of both nodes (the last arrive within the fusion horizon's wall time)
        navros.spin_until(node, lambda: col.count("/nav/corrected") >= n_ins and col.count("/control/corrected") >= n_ins, 5.0)
        # a request over the bound is refused whole, naming it
        calls.call("set", "over", lambda q: setattr(q, "parameters", _entries(1025, "bank")))
        assert navros.spin_until(node, calls.all_done, 10.0), nodes[0].output()[-3000:]
        nk.wait_fresh_diagnostics(node, col, 3.0)
        out = {"ins": n_ins, "corrected": col.count("/nav/corrected"), "control": col.count("/control/corrected")}
        res = {c["label"]: c for c in calls.calls}
        out["set_results"] = [(r.successful, r.reason) for r in res["set_parameters"]["fut"].result().results]
        a = res["set_parameters_atomically"]["fut"].result().result
        out["atomic_result"] = (a.successful, a.reason)
        out["over_results"] = [(r.successful, r.reason) for r in res["over"]["fut"].result().results]
        out["round_trip_ms"] = {k: 1e3 * (c["done"] - c["sent"]) for k, c in res.items()}
        out["filter"] = nk.diag_values(col.last("/diagnostics"), ": filter")
        out["ins_input"] = nk.diag_values(col.last("/diagnostics"), "input /ins/solution")
        out["alive"] = all(n.alive() for n in nodes)
        for n in nodes:
            n.stop()
        out["log"] = nodes[0].output()
    finally:
        navros.shutdown()
    return out


def test_a_600_entry_request_is_one_reconfiguration_on_both_set_services_and_loses_no_ins():
    """Issue 23 (regression): 600 entries were 512 rebuilds one by one (2.2 s) on set_parameters,
    88 refused, 58 INS lost; now each service applies them in one reconfiguration."""
    r = run_in_netns(_big_request_case, timeout_s=120)
    assert r["alive"], r["log"][-3000:]
    assert len(r["set_results"]) == 600 and all(ok for ok, _ in r["set_results"]), r["set_results"][:3]
    assert r["atomic_result"] == (True, ""), r["atomic_result"]
    assert len(r["over_results"]) == 1025 and not any(ok for ok, _ in r["over_results"]) and "at most 1024" in r["over_results"][0][1], r["over_results"][:1]
    # one rebuild per request: two reconfigurations in all (the refused one changed nothing)
    assert r["filter"]["reconfigurations"] == "2", r["filter"]
    assert r["filter"]["estimator"] == "adaptive", r["filter"]
    lines = [ln for ln in r["log"].splitlines() if "applied in one reconfiguration" in ln]
    assert len(lines) == 2, lines
    node_ms = [float(ln.rsplit(" in ", 1)[1].split(" ms")[0]) for ln in lines]
    lost = r["ins"] - r["corrected"]
    print(f"[rclpy] 500 Hz INS, {r['ins']} published: corrected {r['corrected']} (lost {lost}), control {r['control']} "
          f"(lost {r['ins'] - r['control']}); set_parameters 600 entries: node {node_ms[0]:.1f} ms, round trip "
          f"{r['round_trip_ms']['set_parameters']:.1f} ms; set_parameters_atomically 600: node {node_ms[1]:.1f} ms, round trip "
          f"{r['round_trip_ms']['set_parameters_atomically']:.1f} ms; reconfigurations {r['filter']['reconfigurations']}")
    assert r["control"] == r["ins"], (r["control"], r["ins"])
    assert r["corrected"] == r["ins"], f"lost {lost} INS while the requests were applied"
    assert r["ins_input"]["lost"] == "0", r["ins_input"]


SWITCHES_AT = [14.0, 15.0, 16.0, 17.0] + [18.0 + 0.05 * k for k in range(40)]
KINDS = ["kalman", "adaptive", "jazwinski", "bank"]
GNSS_OFF_S, GNSS_ON_S, RESET_S, END_S = 35.0, 40.0, 45.0, 55.0


@nk.reaped
def _switch_case():
    records = _log(END_S, 100.0)
    nodes = _node_pair()
    navros.init()
    try:
        node = navros.create_node("switch_probe")
        col = nk.Collector(node, {"/nav/corrected": nk.OUTPUTS["/nav/corrected"], "/control/corrected": nk.OUTPUTS["/nav/corrected"],
                                  "/nav/error_estimate": nk.OUTPUTS["/nav/error_estimate"], "/diagnostics": nk.OUTPUTS["/diagnostics"],
                                  "/control/diagnostics": nk.OUTPUTS["/diagnostics"], "/rosout": "rcl_interfaces/msg/Log"}, depth=5000)
        player = nk.Player(node, depth=1000)
        calls = Calls(_clients(node))
        P = navros.get_message("rcl_interfaces/msg/Parameter")

        def setting(name, value):
            return lambda q: setattr(q, "parameters", [P(name=name, value=parameter_value(value))])
        _wait_services(node, calls, nodes)
        assert navros.spin_until(node, lambda: all(p.get_subscription_count() >= 2 for p in player.pub.values()), 20.0)
        assert col.matched(node), [n.output() for n in nodes]
        plan = [(t, "set", f"estimator {KINDS[(k + 1) % 4]}", setting("filter.estimator", KINDS[(k + 1) % 4]))
                for k, t in enumerate(SWITCHES_AT)]
        plan += [(GNSS_OFF_S, "set", "gnss off", setting("filter.gnss_velocity.enabled", False)),
                 (GNSS_ON_S, "set", "gnss on", setting("filter.gnss_velocity.enabled", True)),
                 (RESET_S, "reset", "reset", None)]

        def tick(t):
            calls.poll()
            while plan and t >= plan[0][0]:
                _, service, label, fill = plan.pop(0)
                calls.call(service, label, fill)
        player.play(node, records, rate_factor=4.0, on_tick=tick)
        assert navros.spin_until(node, calls.all_done, 10.0)
        navros.spin_until(node, lambda: col.msgs["/nav/corrected"] and nk.stamp_of(col.last("/nav/corrected")) >= END_S - 0.02, 5.0)
        nk.wait_fresh_diagnostics(node, col, 3.0)
        truth, ins = judges.truth_and_ins(records)

        def errs(topic):
            return judges.errors([(w, m.header.stamp.sec, m.header.stamp.nanosec, m.velocity.x, m.velocity.y, 0.0, "")
                                  for w, m in col.msgs[topic]], truth, ins)
        out = {"sw": errs("/nav/corrected"), "ctl": errs("/control/corrected")}
        out["modes"] = [(nk.stamp_of(m), m.mode, m.estimator) for _, m in col.msgs["/nav/error_estimate"]]
        res = {c["label"]: c["fut"].result() for c in calls.calls}
        out["set_ok"] = all(all(x.successful for x in v.results) for k, v in res.items() if k != "reset")
        out["reset"] = (res["reset"].success, res["reset"].message)
        out["rosout"] = [m.msg for _, m in col.msgs["/rosout"] if "reset on request" in m.msg]
        out["filter"] = nk.diag_values(col.last("/diagnostics"), ": filter")
        out["control_filter"] = nk.diag_values(col.last("/control/diagnostics"), ": filter")
        out["gnss_aid"] = [nk.diag_values(col.last(t), "aid gnss_velocity") for t in ("/diagnostics", "/control/diagnostics")]
        out["alive"] = all(n.alive() for n in nodes)
        for n in nodes:
            n.stop()
        out["log"] = nodes[0].output()
    finally:
        navros.shutdown()
    return out


def _mode_at(modes, t0, t1):
    return sorted({m for t, m, _ in modes if t0 <= t < t1})


def test_switch_burst_reset_and_gnss_enabled_switch_against_a_control_node():
    """Issue 23 (regression): kalman → adaptive → jazwinski → bank once a second, then 40
    switches 50 ms apart, degraded the estimate to 0.04–0.065 m/s (control 0.006–0.014) and gated
    honest GNSS; then GNSS off and on (the mode follows), then `~/reset`."""
    r = run_in_netns(_switch_case, timeout_s=150)
    assert r["alive"], r["log"][-3000:]
    assert r["set_ok"], r["log"][-3000:]
    spans = [("before", 10.0, 14.0), ("once a second", 14.0, 18.0), ("burst", 18.0, 20.0), ("15 s after", 20.0, 35.0),
             ("gnss off", GNSS_OFF_S + 1.0, GNSS_ON_S), ("gnss back", GNSS_ON_S + 1.0, RESET_S),
             ("2 s after reset", RESET_S + 1.0, RESET_S + 3.0), ("end", RESET_S + 5.0, END_S)]
    w = {name: (judges.window(r["sw"], a, b), judges.window(r["ctl"], a, b)) for name, a, b in spans}
    modes = {name: _mode_at(r["modes"], a, b) for name, a, b in spans}
    for name, _, _ in spans:
        s, c = w[name]
        print(f"[rclpy] {name:>16}: switched node {s['cor']:.4f} m/s (n {s['n']}), control {c['cor']:.4f} m/s; mode {modes[name]}")
    gated = [int(a["rejected_gate"]) for a in r["gnss_aid"]]
    print(f"[rclpy] reset reply: {r['reset']}; filter: reconfigurations {r['filter'].get('reconfigurations')}, "
          f"requested_resets {r['filter'].get('requested_resets')}; GNSS velocity gated: switched node {gated[0]}, control {gated[1]}")
    for name in ("once a second", "burst", "15 s after"):
        s, c = w[name]
        assert s["n"] > 100 and s["cor"] <= 1.3 * c["cor"] + 2e-3, (name, s, c)
    assert r["filter"]["reconfigurations"] == str(len(SWITCHES_AT) + 2), r["filter"]
    # no honest GNSS sample gated for the switches (the reset's re-convergence may gate a few)
    assert gated[0] <= gated[1] + 10, gated
    # GNSS off: the DISS carries on (mode diss), no rebuild; back on: gnss_diss
    assert modes["gnss off"] == ["diss"] and modes["gnss back"] == ["gnss_diss"], modes
    assert w["gnss off"][0]["cor"] < 0.05, w["gnss off"]
    # the reset: answered, counted, on /rosout; the estimate starts over and converges again
    ok, message = r["reset"]
    assert ok and "reset on request" in message and "prior" in message, r["reset"]
    assert r["filter"]["requested_resets"] == "1" and r["filter"]["resets"] == "0", r["filter"]
    assert r["rosout"], "the reset notice on /rosout"
    assert w["end"][0]["cor"] < 0.05, w["end"]
