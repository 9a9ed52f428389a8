"""The node as a managed lifecycle node (REP-2006, issue 23 item 4), driven as a lifecycle manager
or `ros2 lifecycle set` drives it: real rclpy service clients of lifecycle_msgs/srv/ChangeState,
GetState, GetAvailableStates and GetAvailableTransitions over Fast DDS, and a subscription to
~/transition_event. rclpy has no lifecycle client class (rclpy.lifecycle holds the server side:
LifecycleNode, LifecyclePublisher, ManagedEntity), so these are plain clients with the
lifecycle_msgs types, as `ros2 lifecycle` makes them. An rclpy LifecycleNode in the same process
is the oracle of what rcl_lifecycle (rclcpp's and rclpy's state machine) answers.

The flight (autostart false, a bad `filter.max_latency_s` at start): configure refused (through
errorprocessing back to unconfigured), the parameter fixed through the parameter services,
configure → inactive, activate → outputs, deactivate → none, activate → outputs, deactivate,
cleanup → unconfigured, shutdown → finalized; an invalid transition refused on the way. Each
phase gets its own INS stamps, and every sensor message of a phase is acknowledged before the
next request (the node takes what reached it before a transition), so what flowed in each phase
is exact.
"""

from __future__ import annotations

import time

import pytest

import navros
from navros.hermetic import run_in_netns
from navros.params import ParameterClient
import nodekit as nk

pytestmark = pytest.mark.real_rclpy

NODE = "/nav_correction_node"
PHASE_S = 2.0       # flight time per phase, s
RATE = 6.0          # time compression of the player

# (requests by label, phase name): each phase is flown after its requests
PLAN = [
    ((), "unconfigured (configure refused)"),
    (("configure",), "inactive"),
    (("activate",), "active"),
    (("deactivate",), "inactive"),
    (("activate",), "active (again)"),
    (("deactivate", "cleanup"), "unconfigured"),
    (("shutdown",), "finalized"),
]


class Lifecycle:
    """The lifecycle services of one node, called with rclpy's own clients."""

    def __init__(self, node, target: str):
        from lifecycle_msgs import srv
        self.node, self.raw = node, node._node
        self.types = {"change_state": srv.ChangeState, "get_state": srv.GetState,
                      "get_available_states": srv.GetAvailableStates,
                      "get_available_transitions": srv.GetAvailableTransitions}
        self.clients = {s: self.raw.create_client(t, f"{target}/{s}") for s, t in self.types.items()}

    def wait(self, timeout_s: float) -> bool:
        return navros.spin_until(self.node, lambda: all(c.service_is_ready() for c in self.clients.values()), timeout_s)

    def call(self, service: str, timeout_s: float = 5.0, **fields):
        req = self.types[service].Request()
        for k, v in fields.items():
            setattr(req, k, v)
        fut = self.clients[service].call_async(req)
        assert navros.spin_until(self.node, fut.done, timeout_s), f"{service}: no reply within {timeout_s} s"
        return fut.result()

    def change(self, label: str = "", id: int = 0) -> bool:
        from lifecycle_msgs.msg import Transition
        return bool(self.call("change_state", transition=Transition(id=id, label=label)).success)

    def state(self):
        s = self.call("get_state").current_state
        return (s.id, s.label)

    def transitions(self):
        return [(d.transition.id, d.transition.label, d.start_state.id, d.goal_state.id)
                for d in self.call("get_available_transitions").available_transitions]

    def states(self):
        return [(s.id, s.label) for s in self.call("get_available_states").available_states]


@nk.reaped
def _lifecycle_case():
    from rclpy.lifecycle import LifecycleNode
    n_phases = len(PLAN)
    records = nk.read_log(nk.simulate(PHASE_S * n_phases + 0.5, nk.BIG_ERRORS))
    node_proc = nk.NodeProcess("nav_correction_node", ["-p", "autostart:=false", "-p", "diagnostics_period_s:=0.1",
                                                       "-p", "filter.max_latency_s:=-1.0"])
    navros.init()
    out = {"phases": [], "refused": {}}
    try:
        node = navros.create_node("lifecycle_probe")
        oracle = LifecycleNode("oracle")          # rcl_lifecycle's own answers
        node._executor.add_node(oracle)
        events = []
        ev_sub = node.create_subscription("lifecycle_msgs/msg/TransitionEvent", f"{NODE}/transition_event",
                                          lambda e: events.append((e.start_state.id, e.goal_state.id, e.transition.id,
                                                                   e.transition.label, e.timestamp)), qos_depth=100)
        col = nk.Collector(node, {t: nk.OUTPUTS[t] for t in ("/nav/corrected", "/nav/odometry", "/nav/error_estimate", "/diagnostics")})
        player = nk.Player(node, depth=1000)
        life, theirs = Lifecycle(node, NODE), Lifecycle(node, "/oracle")
        params = ParameterClient(node, NODE)
        assert life.wait(20.0) and theirs.wait(10.0) and params.wait_for_services(10.0), node_proc.output()
        assert player.wait_matched(node, col) and nk.publishers_matched(node, [ev_sub], 10.0), node_proc.output()
        out["states"], out["oracle_states"] = life.states(), theirs.states()

        def answers(phase):
            return dict(state=life.state(), transitions=life.transitions(), oracle=theirs.transitions(),
                        estimator=params.get(["filter.estimator"])[0])

        # configure with the bad setting: refused via errorprocessing; the parameter services still work
        out["first_state"] = life.state()
        out["bad_configure"] = life.change("configure")
        out["after_bad_configure"] = life.state()
        out["invalid_activate"] = life.change("activate")
        out["fix"] = params.set({"filter.max_latency_s": 1.0})
        for i, (request, name) in enumerate(PLAN):
            t_req = time.time()
            ok = None
            for label in request:
                ok = life.change(label) if ok in (None, True) else ok
                assert theirs.change(label), f"the oracle refused {label}"
            t_resp = time.time()
            a = answers(name)
            if name == "inactive" and i == 1:
                # an invalid transition by id: deactivate (4) from inactive
                out["refused"]["deactivate_from_inactive"] = (life.change(id=4), life.state())
            t0 = i * PHASE_S
            sent = dict(player.sent)
            marks = nk.Marks()
            player.play(node, records, rate_factor=RATE, t_from=t0, t_to=t0 + PHASE_S, marks=marks)
            for p in player.pub.values():
                # every message of the phase reached the node before the next request
                assert p.wait_for_all_acked(navros_duration(5.0)), f"{name}: the node did not acknowledge the phase's input"
            ins = player.sent["ins"] - sent.get("ins", 0)
            sent_all = sum(player.sent.values()) - sum(sent.values())
            out["phases"].append(dict(name=name, request=" + ".join(request), ok=ok, t0=t0, t_req=t_req, t_resp=t_resp, ins=ins,
                                      sent_all=sent_all, ins_stamps=marks.t,
                                      alive=node_proc.alive(), **a))
        out["end_state"] = life.state()
        out["end_transitions"] = life.transitions()
        out["refused"]["configure_from_finalized"] = (life.change("configure"), life.state())
        # the outputs of the active phases are out (published before the replies): wait for them
        active = [p for p in out["phases"] if p["name"].startswith("active")]
        want = sum(p["ins"] for p in active)
        navros.spin_until(node, lambda: sum(1 for _, m in col.msgs["/nav/corrected"]) >= want, 5.0)
        navros.spin_until(node, lambda: len(events) >= 17, 3.0)
        out["events"] = list(events)
        out["outputs"] = {t: [(w, nk.stamp_of(m)) for w, m in ms] for t, ms in col.msgs.items()}
        out["alive_finalized"] = node_proc.alive()
        node_proc.stop()
        out["log"] = node_proc.output()
        node._executor.remove_node(oracle)
        oracle.destroy_node()
    finally:
        navros.shutdown()
    return out


def navros_duration(s: float):
    from rclpy.duration import Duration
    return Duration(seconds=s)


def _flowed(r) -> list:
    """Per phase: outputs stamped with one of the phase's INS stamps (corrected, odometry) or within
    the phase's flight time (estimates: fusion-horizon stamps), and the /diagnostics the node
    stamped between the phase's transition and the next request."""
    rows = []
    phases = r["phases"]
    for i, p in enumerate(phases):
        lo, hi = p["t0"], p["t0"] + PHASE_S
        wall_lo = p["t_resp"]
        wall_hi = phases[i + 1]["t_req"] if i + 1 < len(phases) else float("inf")
        ins = {round(t, 6) for t in p["ins_stamps"]}
        count = {t: sum(1 for _, s in r["outputs"][t] if round(s, 6) in ins) for t in ("/nav/corrected", "/nav/odometry")}
        count["/nav/error_estimate"] = sum(1 for _, s in r["outputs"]["/nav/error_estimate"] if lo <= s < hi)
        count["/diagnostics"] = sum(1 for _, s in r["outputs"]["/diagnostics"] if wall_lo < s < wall_hi)
        rows.append(dict(p, **count))
    return rows


def test_lifecycle_transitions_driven_by_rclpy_clients():
    r = run_in_netns(_lifecycle_case, timeout_s=120)
    log = r["log"]
    # the machine is rcl_lifecycle's: the same states and, in every state, the same transitions
    assert r["states"] == r["oracle_states"] and len(r["states"]) == 11, (r["states"], r["oracle_states"])
    for p in r["phases"]:
        assert p["transitions"] == p["oracle"], (p["name"], p["transitions"], p["oracle"])
    assert r["end_transitions"] == [], r["end_transitions"]

    # autostart false: unconfigured; a configure the parameters do not allow goes through
    # errorprocessing back to unconfigured; an invalid transition is refused, changing nothing
    assert r["first_state"] == (1, "unconfigured"), r["first_state"]
    assert r["bad_configure"] is False and r["after_bad_configure"] == (1, "unconfigured"), r
    assert "filter.max_latency_s" in log, log[-3000:]
    assert r["invalid_activate"] is False, r
    assert r["fix"] == [(True, "")], r["fix"]
    assert r["refused"]["deactivate_from_inactive"] == (False, (2, "inactive")), r["refused"]
    assert r["refused"]["configure_from_finalized"] == (False, (4, "finalized")), r["refused"]

    want_state = {"unconfigured (configure refused)": 1, "inactive": 2, "active": 3, "active (again)": 3,
                  "unconfigured": 1, "finalized": 4}
    rows = _flowed(r)
    print("\n[rclpy] lifecycle transitions driven by rclpy's clients (state, answer, what flowed per phase):")
    print(f"  started (autostart false) → {r['first_state']}; configure with filter.max_latency_s = -1 → "
          f"success {r['bad_configure']}, {r['after_bad_configure']} (events 1→10→15→1); activate from unconfigured → "
          f"{r['invalid_activate']}; set filter.max_latency_s = 1.0 → {r['fix']}; deactivate (id 4) from inactive → "
          f"{r['refused']['deactivate_from_inactive']}; configure from finalized → {r['refused']['configure_from_finalized']}")
    for row in rows:
        print(f"  {row['request'] or '(start)':>20} → {row['state'][1]:<12} ok={row['ok']!s:<5} INS sent {row['ins']:>3}: "
              f"corrected {row['/nav/corrected']:>3}, odometry {row['/nav/odometry']:>3}, "
              f"error_estimate {row['/nav/error_estimate']:>3}, diagnostics {row['/diagnostics']:>2}; "
              f"parameter get: {row['estimator']}")
    for row in rows:
        name = row["name"]
        assert row["state"][0] == want_state[name], (name, row["state"])
        assert row["ok"] in (None, True), (name, row["ok"])
        assert row["alive"], (name, log[-3000:])
        assert row["estimator"] == "kalman", (name, row["estimator"])   # the parameter services answer in every state
        assert row["ins"] > 50, row
        if row["state"][0] == 3:
            # active: every INS of the phase corrected, estimates and diagnostics out
            assert row["/nav/corrected"] == row["ins"] and row["/nav/odometry"] == row["ins"], row
            assert row["/nav/error_estimate"] > 0 and row["/diagnostics"] > 0, row
        else:
            # not active: read and dropped, nothing out, /diagnostics neither
            assert row["/nav/corrected"] == row["/nav/odometry"] == row["/diagnostics"] == 0, row
            assert row["/nav/error_estimate"] == 0, row
    # every sensor message that reached the node while not active was read, dropped and counted
    # (the count is in the log line of each transition and of the shutdown)
    import re
    dropped = sum(row["sent_all"] for row in rows if row["state"][0] != 3)
    m = re.search(r"shutting down: .*; (\d+) sensor messages read and dropped while not active", log)
    assert m and int(m.group(1)) == dropped, (dropped, log[-2000:])

    # ~/transition_event: every step with its start and goal (and, beyond rcl, the transition)
    steps = [(s, g) for s, g, _, _, _ in r["events"]]
    want = [(1, 10), (10, 15), (15, 1),             # configure refused: errorprocessing → unconfigured
            (1, 10), (10, 2), (2, 13), (13, 3), (3, 14), (14, 2), (2, 13), (13, 3),
            (3, 14), (14, 2), (2, 11), (11, 1), (1, 12), (12, 4)]
    assert steps == want, steps
    labels = [(t, label) for _, _, t, label, _ in r["events"]]
    assert labels[:3] == [(1, "configure"), (12, "transition_error"), (60, "transition_success")], labels
    assert labels[-2:] == [(5, "shutdown"), (50, "transition_success")], labels
    assert all(ts > 0 for *_, ts in r["events"]), r["events"]
    assert r["alive_finalized"], "finalized: the node stays up until SIGINT"
    print(f"[rclpy] {len(steps)} transition events: {steps}; sensor messages read and dropped while not active: {dropped}")


STANDARD = nk.ROOT + "/msg/standard/lifecycle_msgs"


class CycloneLifecycle:
    """The same services over plain Cyclone DDS in rmw_cyclonedds_cpp's request/reply mapping (a
    16-byte header — client id, sequence — before each payload), the types built from the repo's
    copies of the Jazzy definitions (msg/standard/lifecycle_msgs)."""

    def __init__(self, node, target: str):
        import random
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic
        from navros.cyclone import facade, stdmsgs
        from navros.cyclone.msgs import get_service, register_message
        for m in ("State", "Transition", "TransitionDescription"):
            with open(f"{STANDARD}/msg/{m}.msg", encoding="utf-8") as f:
                register_message(f"lifecycle_msgs/{m}", f.read())
        self.node, self.guid, self.seq, self.ends = node, random.getrandbits(63) | 1, 0, {}
        part = node.context.participant
        for s, t in (("change_state", "ChangeState"), ("get_state", "GetState"),
                     ("get_available_transitions", "GetAvailableTransitions")):
            with open(f"{STANDARD}/srv/{t}.srv", encoding="utf-8") as f:
                q, a = f.read().split("---")
            # rosidl gives an empty request one byte
            if not [ln for ln in q.splitlines() if ln.strip() and not ln.strip().startswith("#")]:
                q = "uint8 structure_needs_at_least_one_member\n"
            stdmsgs.SERVICES[f"lifecycle_msgs/{t}"] = (q, a)
            Req, Resp = get_service(f"lifecycle_msgs/srv/{t}")
            self.ends[s] = (Req, DataWriter(part, Topic(part, f"rq{target}/{s}Request", Req), qos=facade.qos(10)),
                            DataReader(part, Topic(part, f"rr{target}/{s}Reply", Resp), qos=facade.qos(10)))

    def wait(self, timeout_s: float) -> bool:
        """Until every request writer and reply reader has matched both of the node's endpoints: it
        serves each service in both mappings on the same topics. Matched to one only, the first
        request could reach the Fast DDS-mapping server alone, whose reply this client cannot
        decode: no reply (seen once in a cold run)."""
        return navros.spin_until(self.node, lambda: all(len(w.get_matched_subscriptions()) >= 2 and len(r.get_matched_publications()) >= 2
                                                        for _, w, r in self.ends.values()), timeout_s)

    def call(self, service: str, timeout_s: float = 5.0, **fields):
        Req, w, r = self.ends[service]
        self.seq += 1
        seq, got = self.seq, []
        w.write(Req(navros_request_guid=self.guid, navros_request_seq=seq, **fields))

        def answered():
            got.extend(s for s in r.take(N=16) if s.navros_request_guid == self.guid and s.navros_request_seq == seq)
            return bool(got)
        assert navros.spin_until(self.node, answered, timeout_s), f"{service}: no reply in rmw_cyclonedds_cpp's mapping"
        return got[0]

    def change(self, label: str) -> bool:
        from navros.cyclone.msgs import get_message
        return bool(self.call("change_state", transition=get_message("lifecycle_msgs/Transition")(id=0, label=label)).success)

    def state(self):
        s = self.call("get_state", structure_needs_at_least_one_member=0).current_state
        return (s.id, s.label)

    def transitions(self):
        return [(d.transition.id, d.transition.label, d.start_state.id, d.goal_state.id)
                for d in self.call("get_available_transitions", structure_needs_at_least_one_member=0).available_transitions]


@nk.reaped
def _cyclone_autostart_case():
    node_proc = nk.NodeProcess("nav_correction_node", [])      # autostart: the default
    navros.init()
    try:
        node = navros.create_node("cyclone_lifecycle")
        life = CycloneLifecycle(node, NODE)
        assert life.wait(20.0), node_proc.output()
        out = dict(autostarted=life.state(), transitions=life.transitions(), deactivate=life.change("deactivate"),
                   after=life.state(), invalid=life.change("configure"), cleanup=life.change("cleanup"), end=life.state())
        node_proc.stop()
        out["log"] = node_proc.output()
    finally:
        navros.shutdown()
    return out


def test_lifecycle_services_in_rmw_cyclonedds_mapping_and_autostart():
    """A node started as `ros2 run` starts it (autostart) is active, having configured and
    activated itself; a Cyclone DDS client (rmw_cyclonedds_cpp's mapping) drives it too."""
    r = run_in_netns(_cyclone_autostart_case, backend="cyclonedds", timeout_s=60)
    assert r["autostarted"] == (3, "active"), r
    assert r["transitions"] == [(4, "deactivate", 3, 14), (7, "shutdown", 3, 12)], r["transitions"]
    assert r["deactivate"] is True and r["after"] == (2, "inactive"), r
    assert r["invalid"] is False, r
    assert r["cleanup"] is True and r["end"] == (1, "unconfigured"), r
    log = r["log"]
    assert "lifecycle: configure done: unconfigured → configuring → inactive" in log, log[-2000:]
    assert "lifecycle: activate done: inactive → activating → active" in log, log[-2000:]
    print(f"[cyclone] autostart → {r['autostarted']}; deactivate → {r['after']}; configure from inactive refused; "
          f"cleanup → {r['end']}")
