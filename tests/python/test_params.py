"""The node's rcl_interfaces parameter services (issue 12), called as `ros2 param` calls them: real
rclpy's own service clients over Fast DDS (rmw_fastrtps_cpp's request/reply mapping). The node
answers rmw_cyclonedds_cpp's mapping too (a server per mapping): that is the Cyclone interop
suite's (test_cyclone_interop.py); `navros_cli param` is test_cli.py's.

What `ros2 param` shows: list = every parameter of config/nav_correction_node.yaml; get = the values
in force; describe = type, description, read-only; set of filter.* = validated as a parameter file
is, the estimator rebuilt (ErrorEstimate.estimator), announced on /parameter_events; an invalid
value or a read-only parameter refused with the reason, changing nothing.
"""

from __future__ import annotations

import math
import os

import pytest
import yaml

import navros
from navros.hermetic import run_in_netns
from navros.params import DOUBLE, INTEGER, NOT_SET, STRING, ParameterClient, event_summary, events
import nodekit as nk

pytestmark = pytest.mark.real_rclpy

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _file_parameters() -> dict:
    """config/nav_correction_node.yaml flattened to dotted names, as the node lists them."""
    with open(os.path.join(ROOT, "config", "nav_correction_node.yaml"), encoding="utf-8") as f:
        doc = yaml.safe_load(f)["nav_correction_node"]["ros__parameters"]
    out = {}

    def walk(prefix, v):
        if isinstance(v, dict) and v:
            for k, x in v.items():
                walk(f"{prefix}.{k}" if prefix else str(k), x)
        else:
            out[prefix] = v
    walk("", doc)
    return out


def _same(a, b) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        return a is not None and b is not None and math.isclose(float(a), float(b), rel_tol=1e-12)
    return a == b


@nk.reaped
def _params_case():
    records = nk.read_log(nk.simulate(24.0, {"ins_errors": {"initial_velocity_error_mps": [0.5, -0.4]}}))
    node_proc = nk.NodeProcess("nav_correction_node", ["-p", "diagnostics_period_s:=0.5"])
    navros.init()
    try:
        node = navros.create_node("param_probe")
        got_events = []
        ev_sub = events(node, got_events.append)
        col = nk.Collector(node, {"/nav/error_estimate": nk.OUTPUTS["/nav/error_estimate"]})
        player = nk.Player(node)
        client = ParameterClient(node, "/nav_correction_node")
        assert client.wait_for_services(20.0), "parameter services not discovered:\n" + node_proc.output()
        assert player.wait_matched(node), node_proc.output()
        # the node has two /parameter_events writers: ros2-client's own (never written) and ours
        assert navros.spin_until(node, lambda: ev_sub.get_publisher_count() >= 2, 10.0), ev_sub.get_publisher_count()
        out = {}
        names, prefixes = client.list()
        out["names"], out["prefixes"] = names, prefixes
        out["under_filter_kalman"] = client.list(["filter.kalman"], 0)
        out["values"] = dict(zip(names, client.get(names)))
        out["get_unknown"] = client.get(["no.such.parameter"])
        out["types"] = client.get_types(["qos_depth", "filter.estimator", "filter.kalman.q_scale", "filter.adaptive.overload_window"])
        out["describe"] = client.describe(["qos_depth", "filter.estimator", "filter.gnss_fix.enabled"])

        player.play(node, records, rate_factor=4.0, t_to=8.0)
        est = col.msgs["/nav/error_estimate"]
        # the node has caught up with what was played, so what came before the set is the old estimator's
        navros.spin_until(node, lambda: est and nk.stamp_of(est[-1][1]) >= 7.0, 5.0)
        n_before = len(est)
        out["set_ok"] = client.set({"filter.estimator": "jazwinski"})
        n_after = len(est)
        player.play(node, records, rate_factor=4.0, t_from=8.0, t_to=14.0)
        out["set_bad"] = client.set({"filter.estimator": "best"})
        out["set_ro"] = client.set({"qos_depth": 3})
        out["set_gnss_fix"] = client.set({"filter.gnss_fix.enabled": True})
        out["atomic_bad"] = client.set_atomically({"filter.jazwinski.window": 20, "filter.kalman.q_scale": -1.0})
        out["after_refusals"] = client.get(["filter.estimator", "filter.jazwinski.window", "filter.kalman.q_scale", "qos_depth"])
        out["atomic_ok"] = client.set_atomically({"filter.jazwinski.window": 20, "filter.kalman.q_scale": 2})
        out["after_atomic"] = client.get(["filter.jazwinski.window", "filter.kalman.q_scale"])
        # an option set field by field replaces its null (new names, the null deleted)
        out["option_set"] = client.set({"filter.jazwinski.overload_window.n_min": 3})
        out["option_list"] = client.list(["filter.jazwinski"], 0)[0]
        # one request is one reconfiguration (issue 23): a change, a group that is no parameter and a
        # typo are refused whole, each entry answered
        out["mixed"] = client.set({"filter.gnss_velocity.gate.probability": 0.999, "filter.kalman": None,
                                   "filter.gnss_velocity.gate_probabilty": 0.5})
        # NOT_SET on an option: the gate is off (rclcpp reports it deleted)
        out["unset"] = client.set({"filter.gnss_velocity.gate.probability": None})
        out["after_unset"] = client.get(["filter.gnss_velocity.gate.probability"])
        out["depth1"] = client.list([], 1)[0]
        player.play(node, records, rate_factor=4.0, t_from=14.0)
        navros.spin_until(node, lambda: len(got_events) >= 4, 3.0)
        out["events"] = [event_summary(e) for e in got_events]
        out["before_set"] = [m.estimator for _, m in est[:n_before]]
        out["after_set"] = [m.estimator for _, m in est[n_after:]]
        out["alive"] = node_proc.alive()
        node_proc.stop()
        out["log"] = node_proc.output()
    finally:
        navros.shutdown()
    return out


def test_ros2_param_list_get_describe_set_against_the_node():
    r = run_in_netns(_params_case, timeout_s=150)
    file_params = _file_parameters()
    # list: every parameter of the annotated file, nothing else
    assert sorted(r["names"]) == sorted(file_params), (set(r["names"]) ^ set(file_params))
    assert "filter" in r["prefixes"] and "filter.jazwinski" in r["prefixes"]
    assert r["under_filter_kalman"][0] == ["filter.kalman.q_scale"], r["under_filter_kalman"]
    # get: the values in force: the file's (it is the defaults) but for the -p override at start
    in_force = dict(file_params, diagnostics_period_s=0.5)
    wrong = {k: (v, in_force[k]) for k, v in r["values"].items() if not _same(v, in_force[k])}
    assert not wrong, wrong
    assert r["get_unknown"] == [None]
    assert r["types"] == [INTEGER, STRING, DOUBLE, NOT_SET], r["types"]
    qd, est, fix = r["describe"]
    assert qd["read_only"] and qd["type"] == INTEGER and "keep-last depth" in qd["description"], qd
    assert not est["read_only"] and "jazwinski" in est["description"], est
    assert fix["read_only"], fix
    print(f"[rclpy] list {len(r['names'])} parameters; describe qos_depth: {qd['description'][:60]}…")

    # set: the estimator switches (visible in ErrorEstimate.estimator), refusals change nothing
    assert r["set_ok"] == [(True, "")], r["set_ok"]
    (ok, why), = r["set_bad"]
    assert not ok and "filter.estimator" in why and "best" in why, why
    (ok, why), = r["set_ro"]
    assert not ok and "qos_depth" in why and "read-only" in why, why
    (ok, why), = r["set_gnss_fix"]
    assert not ok and "gnss_fix.enabled" in why, why
    ok, why = r["atomic_bad"]
    assert not ok and "filter.kalman.q_scale" in why, why
    assert r["after_refusals"][0] == "jazwinski" and r["after_refusals"][1] == 50, r["after_refusals"]
    assert _same(r["after_refusals"][2], 1.0) and r["after_refusals"][3] == 1000, r["after_refusals"]
    assert r["atomic_ok"] == (True, ""), r["atomic_ok"]
    assert r["after_atomic"][0] == 20 and _same(r["after_atomic"][1], 2.0), r["after_atomic"]
    assert r["option_set"] == [(True, "")], r["option_set"]
    assert "filter.jazwinski.overload_window.n_min" in r["option_list"], r["option_list"]
    assert "filter.jazwinski.overload_window" not in r["option_list"], r["option_list"]
    before, after = set(r["before_set"]), set(r["after_set"])
    assert before == {"kalman"} and after == {"jazwinski"}, (before, after)
    assert len(r["before_set"]) > 20 and len(r["after_set"]) > 20, (len(r["before_set"]), len(r["after_set"]))
    (ok1, why1), (ok2, why2), (ok3, why3) = r["mixed"]
    assert not ok1 and not ok2 and not ok3, r["mixed"]
    assert why1 == "not applied: `filter.kalman` refused", why1
    assert "filter.kalman" in why2 and "not a parameter" in why2, why2
    assert "gate_probabilty" in why3, why3
    assert r["unset"] == [(True, "")] and r["after_unset"] == [None], (r["unset"], r["after_unset"])
    assert r["depth1"] and all("." not in n for n in r["depth1"]) and "qos_depth" in r["depth1"], r["depth1"]

    # /parameter_events: one event per successful change, none for a refusal
    ev = [e for e in r["events"] if e["node"] == "/nav_correction_node"]
    assert len(ev) == 4, ev
    assert ev[0]["changed"] == {"filter.estimator": "jazwinski"} and not ev[0]["new"], ev[0]
    assert ev[1]["changed"] == {"filter.jazwinski.window": 20, "filter.kalman.q_scale": 2.0}, ev[1]
    assert "filter.jazwinski.overload_window.n_min" in ev[2]["new"], ev[2]
    assert ev[2]["deleted"] == ["filter.jazwinski.overload_window"], ev[2]
    assert ev[3]["deleted"] == ["filter.gnss_velocity.gate.probability"] and not ev[3]["changed"], ev[3]
    assert r["alive"], r["log"]
    print(f"[rclpy] set filter.estimator=jazwinski → ErrorEstimate.estimator {sorted(before)} → {sorted(after)}; "
          f"refused: {r['set_bad'][0][1]!r}; {len(ev)} /parameter_events")


@nk.reaped
def _type_hash_case():
    import rclpy  # real rclpy only (the test is marked real_rclpy)
    node_proc = nk.NodeProcess("nav_correction_node", [])
    navros.init()
    try:
        node = navros.create_node("hash_probe")
        own = node.create_publisher("nav_correction_msgs/msg/CorrectedNavigation", "/hash_probe/own", qos_depth=10)
        got = []
        node.create_subscription("nav_correction_msgs/msg/ErrorEstimate", "/nav/error_estimate", got.append, qos_depth=10)
        # the node's name comes with its ros_discovery_info, which may follow its endpoints
        # (until then rclpy names it _CREATED_BY_BARE_DDS_APP_)
        assert navros.spin_until(node, lambda: any(i.node_name == "nav_correction_node" for i in node.get_publishers_info_by_topic("/nav/corrected")),
                                 20.0), node_proc.output()
        theirs = [(i.node_name, str(i.topic_type_hash)) for i in node.get_publishers_info_by_topic("/nav/corrected")]
        mine = [str(i.topic_type_hash) for i in node.get_publishers_info_by_topic("/hash_probe/own")]
        matched = navros.spin_until(node, lambda: node.count_publishers("/nav/error_estimate") > 0, 10.0)
        # what `ros2 node info` / `ros2 service list` read: the node's services and publishers
        want = {f"/nav_correction_node/{s}" for s in ("list_parameters", "get_parameters", "get_parameter_types",
                                                       "describe_parameters", "set_parameters", "set_parameters_atomically")}
        def services_seen():
            try:  # rclpy raises until ros_discovery_info has named the node
                return want <= {n for n, _ in node.get_service_names_and_types_by_node("nav_correction_node", "/")}
            except Exception:
                return False
        assert navros.spin_until(node, services_seen, 10.0), node_proc.output()
        services = dict(node.get_service_names_and_types_by_node("nav_correction_node", "/"))
        publishers = dict(node.get_publisher_names_and_types_by_node("nav_correction_node", "/"))
        del own
        node_proc.stop()
        return dict(theirs=theirs, mine=mine, matched=matched, rclpy=rclpy.__file__, services=services, publishers=publishers,
                    want=sorted(want))
    finally:
        navros.shutdown()


def test_jazzy_graph_shows_the_node_services_and_no_type_hash():
    """The graph rclpy builds (what `ros2 node info` / `ros2 service list` print) has the node's six
    parameter services and its publishers, /parameter_events among them.

    REP-2011 type hashes travel in USER_DATA; RustDDS 0.15 sends none for its endpoints (it
    neither stores nor serialises a local endpoint's user data). Measured effect on real Jazzy:
    rclpy reports the node's endpoints with type hash INVALID (`ros2 topic info -v` prints the
    same) and matches them anyway; its own endpoints carry RIHS01_…"""
    r = run_in_netns(_type_hash_case, timeout_s=90)
    assert r["theirs"] == [("nav_correction_node", "INVALID")], r
    assert len(r["mine"]) == 1 and r["mine"][0].startswith("RIHS01_"), r
    assert r["matched"], r
    for s in r["want"]:
        assert r["services"].get(s, [""])[0].startswith("rcl_interfaces/srv/"), (s, r["services"])
    assert r["publishers"].get("/parameter_events") == ["rcl_interfaces/msg/ParameterEvent"], r["publishers"]
    assert r["publishers"].get("/nav/corrected") == ["nav_correction_msgs/msg/CorrectedNavigation"], r["publishers"]
    print(f"rclpy graph of the node: {len(r['services'])} services, {len(r['publishers'])} publishers; ", end="")
    print(f"node's /nav/corrected type hash as rclpy sees it: {r['theirs'][0][1]}; rclpy's own: {r['mine'][0][:20]}…")
