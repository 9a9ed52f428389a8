"""/tf and /nav/fix read by a real rclpy consumer (issue 23, item 3).

One flight of platform_sim (manoeuvres) into three nodes at once, in a fresh network namespace:
  A  the defaults but `tf_rate_hz: 20`: /tf carries map → base_link, 20 transforms per second of stamps;
  B  `publish_tf: false` (its other outputs remapped under /b): no /tf publisher, nothing on /tf from it;
  C  `odom_frame: odom`, /tf remapped to /c/tf: map → odom + odom → base_link.
The consumer subscribes to /tf with `tf2_msgs.msg.TFMessage` (built by scripts/jazzy_env.sh with
real rosidl from its definition; tf2_msgs has no wheel on PyPI) at tf2_ros's QoS (reliable,
volatile, keep-last 100), and to A's /nav/odometry, /nav/fix and /nav/error_estimate. Checked:
frames, the rate limit, the translation and rotation against /nav/odometry (exactly), the
quaternion's norm, /nav/fix against /tf (the ENU offset of its latitude/longitude) and its
covariance against /nav/odometry (exactly) and /nav/error_estimate (the σ of dlat/dlon).
"""

from __future__ import annotations

import math
import re
import time

import pytest

import navros
from navros.hermetic import run_in_netns
import nodekit as nk

pytestmark = pytest.mark.real_rclpy

DURATION_S, RATE_FACTOR, TF_RATE_HZ, C_TF_RATE_HZ = 20.0, 5.0, 20.0, 10.0
R_EARTH_M = 6.371e6          # model::EARTH_RADIUS_M: the node's flat-earth ENU about the first fix
UNKNOWN_VARIANCE = 1e6       # wire::convert::UNKNOWN_VARIANCE: what the filter does not estimate (up)


def _outputs_under(prefix: str) -> list:
    """`-r` arguments that move a node's outputs but /tf under `prefix` (/nav/fix → /b/fix)."""
    topics = ("/nav/corrected", "/nav/odometry", "/nav/error_estimate", "/nav/fix", "/diagnostics")
    return [a for t in topics for a in ("-r", f"{t}:={prefix}/{t.rsplit('/', 1)[1]}")]


def _key(h):
    return (h.stamp.sec, h.stamp.nanosec)


@nk.reaped
def _tf_case():
    from tf2_msgs.msg import TFMessage   # the rosidl-generated package, as a tf2 user imports it
    node_a = nk.NodeProcess("nav_correction_node", ["-p", f"tf_rate_hz:={TF_RATE_HZ}"])
    node_b = nk.NodeProcess("nav_correction_node", ["-r", "__node:=navc_no_tf", "-p", "publish_tf:=false", *_outputs_under("/b")])
    node_c = nk.NodeProcess("nav_correction_node", ["-r", "__node:=navc_odom", "-p", "odom_frame:=odom", "-p", f"tf_rate_hz:={C_TF_RATE_HZ}",
                                                    "-r", "/tf:=/c/tf", *_outputs_under("/c")])
    navros.init()
    sim = None
    try:
        judge = navros.create_node("tf_consumer")
        got = {"/tf": [], "/c/tf": []}
        subs = [judge.create_subscription(TFMessage, t, (lambda t: lambda m: got[t].append((time.monotonic(), m)))(t), qos_depth=100)
                for t in got]
        col = nk.Collector(judge, {"/nav/odometry": nk.OUTPUTS["/nav/odometry"], "/nav/fix": "sensor_msgs/msg/NavSatFix",
                                   "/nav/error_estimate": nk.OUTPUTS["/nav/error_estimate"]}, depth=1000)
        # every node up and matched before the flight: the judge sees each one's outputs, the graph
        # each one's INS subscription (the simulator waits for one; RustDDS peers match in ms)
        unmatched = lambda: [(s.topic_name, s.get_publisher_count()) for s in subs + col.subs if s.get_publisher_count() == 0]
        t_match = time.monotonic()
        assert nk.publishers_matched(judge, subs + col.subs, 20.0), (unmatched(), judge.get_topic_names_and_types(), node_a.output(), node_c.output())
        print(f"judge matched every output in {time.monotonic() - t_match:.2f} s")
        assert navros.spin_until(judge, lambda: judge.count_subscribers("/ins/solution") >= 3
                                 and judge.count_publishers("/b/fix") >= 1, 20.0), node_b.output()
        sim = nk.NodeProcess("platform_sim", ["-p", "scenario:=manoeuvres", "-p", f"duration_s:={DURATION_S}", "-p", f"rate_factor:={RATE_FACTOR}",
                                              "-p", "qos_depth:=1000", "-p", "wait_for_subscriber_s:=15.0"])
        navros.spin_until(judge, lambda: not sim.alive(), DURATION_S / RATE_FACTOR + 30.0)
        n_ins = round(DURATION_S * 100)
        odo = col.msgs["/nav/odometry"]
        navros.spin_until(judge, lambda: len(odo) >= n_ins and len(col.msgs["/nav/fix"]) >= n_ins, 10.0)
        navros.spin_until(judge, lambda: False, 0.3)   # anything beyond the last (there should be nothing)
        tf_publishers = sorted(i.node_name for i in judge.get_publishers_info_by_topic("/tf"))
        tf_qos = [(int(i.qos_profile.reliability), int(i.qos_profile.durability))
                  for i in judge.get_publishers_info_by_topic("/tf")]
        b_topics = sorted(t for t, _ in judge.get_publisher_names_and_types_by_node("navc_no_tf", "/"))
        alive = [p.alive() for p in (node_a, node_b, node_c)]
        for p in (node_c, node_b, node_a):
            p.stop()
    finally:
        if sim is not None and sim.alive():
            sim.stop()
        navros.shutdown()
    return dict(tf=[(w, [(t.header.frame_id, t.child_frame_id, _key(t.header), t.transform) for t in m.transforms]) for w, m in got["/tf"]],
                ctf=[[(t.header.frame_id, t.child_frame_id, _key(t.header), t.transform) for t in m.transforms] for _, m in got["/c/tf"]],
                odo={_key(m.header): (m.pose.pose, list(m.pose.covariance), m.header.frame_id, m.child_frame_id) for _, m in odo},
                fix=[(_key(m.header), m.header.frame_id, m.latitude, m.longitude, m.altitude, list(m.position_covariance),
                      m.position_covariance_type, m.status.status, m.status.service) for _, m in col.msgs["/nav/fix"]],
                est={_key(m.header): dict(zip(m.state_names, m.std_devs)) for _, m in col.msgs["/nav/error_estimate"]},
                n_ins=n_ins, alive=alive, tf_publishers=tf_publishers, tf_qos=tf_qos, b_topics=b_topics,
                sim_rc=sim.proc.returncode, sim_log=sim.output()[-2000:],
                logs=[node_a.output(), node_b.output()[-2000:], node_c.output()[-2000:]])


def test_tf_and_nav_fix_read_by_an_rclpy_consumer_frames_rate_translation_covariance():
    r = run_in_netns(_tf_case, timeout_s=120)
    assert r["sim_rc"] == 0 and all(r["alive"]), (r["sim_log"], r["logs"])
    odo, fix, est, tf = r["odo"], r["fix"], r["est"], r["tf"]
    assert len(odo) == r["n_ins"] and len(fix) == r["n_ins"], (len(odo), len(fix), r["n_ins"])

    # publish_tf: false → node B has no /tf publisher (only A has one: tf2_ros's QoS) and nothing
    # of B's came: every stamp on /tf once; B published its other outputs
    assert r["tf_publishers"] == ["nav_correction_node"], r["tf_publishers"]
    assert r["tf_qos"] == [(1, 2)], r["tf_qos"]              # reliable, volatile (DDS does not announce the depth)
    tf_qos = re.search(r" /tf (\S+?)[;,]", r["logs"][0])          # the node's start-up line: every endpoint's QoS
    assert tf_qos and tf_qos.group(1) == "reliable/volatile/keep_last(100)", r["logs"][0][:3000]
    assert "/b/fix" in r["b_topics"] and "/tf" not in r["b_topics"], r["b_topics"]
    stamps = [s for _, ts in tf for (_, _, s, _) in ts]
    assert len(stamps) == len(set(stamps))

    # frames and the rate limit: one map → base_link transform per message, 20 per second of
    # stamps on a steady grid
    assert all(len(ts) == 1 and ts[0][:2] == ("map", "base_link") for _, ts in tf), tf[:2]
    t_s = [s[0] + s[1] * 1e-9 for s in stamps]
    steps = [b - a for a, b in zip(t_s, t_s[1:])]
    expected_n = DURATION_S * TF_RATE_HZ
    assert abs(len(t_s) - expected_n) <= 1, (len(t_s), expected_n)
    assert all(abs(d - 1.0 / TF_RATE_HZ) < 1e-6 for d in steps), sorted(steps)[:3] + sorted(steps)[-3:]
    wall = [w for w, _ in tf]
    wall_hz = (len(wall) - 1) / (wall[-1] - wall[0])

    # the translation and rotation are /nav/odometry's pose at the same stamp, exactly; unit quaternion
    worst_norm = 0.0
    for _, [(parent, child, s, x)] in tf:
        pose, _, frame, child_frame = odo[s]
        assert (frame, child_frame) == (parent, child)
        assert (x.translation.x, x.translation.y, x.translation.z) == (pose.position.x, pose.position.y, pose.position.z), s
        q = x.rotation
        assert (q.x, q.y, q.z, q.w) == (pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w), s
        worst_norm = max(worst_norm, abs(math.sqrt(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2) - 1.0))
        assert all(math.isfinite(v) for v in (x.translation.x, x.translation.y, x.translation.z, q.x, q.y, q.z, q.w))
    assert worst_norm < 1e-12, worst_norm

    # /nav/fix: its latitude/longitude are /tf's ENU offset from the first fix; its covariance is
    # the odometry's east/north block (cross term too), 3×3 ENU, up unknown, COVARIANCE_TYPE_KNOWN
    lat0, lon0 = math.radians(fix[0][2]), math.radians(fix[0][3])
    alt0 = fix[0][4]
    tf_by_stamp = {s: x for _, [(_, _, s, x)] in tf}
    worst_pos = worst_sigma = 0.0
    n_est = 0
    for s, frame, lat, lon, alt, cov, cov_type, status, service in fix:
        assert frame == "base_link" and cov_type == 3 and status == 0 and service in (0, 1), (frame, cov_type, status, service)
        assert len(cov) == 9 and cov[2] == cov[5] == cov[6] == cov[7] == 0.0 and cov[8] == UNKNOWN_VARIANCE
        assert cov[1] == cov[3] and cov[0] > 0 and cov[4] > 0 and cov[0] * cov[4] - cov[1] ** 2 >= 0, cov
        pcov = odo[s][1]
        assert (cov[0], cov[1], cov[3], cov[4]) == (pcov[0], pcov[1], pcov[6], pcov[7]), s
        if s in tf_by_stamp:
            x = tf_by_stamp[s].translation
            dlon = (math.radians(lon) - lon0 + math.pi) % (2 * math.pi) - math.pi
            e, n = dlon * R_EARTH_M * math.cos(lat0), (math.radians(lat) - lat0) * R_EARTH_M
            worst_pos = max(worst_pos, abs(e - x.x), abs(n - x.y), abs(alt - alt0 - x.z))
        # against the filter's own σ (dlon, dlat in rad) where an estimate has the same stamp: the
        # fix's comes from the estimate propagated from the fusion horizon to the INS stamp, the
        # estimate's from the update at that stamp, so close, not equal
        if s in est:
            sd = est[s]
            want = (sd["dlon"] * R_EARTH_M * math.cos(math.radians(lat)), sd["dlat"] * R_EARTH_M)
            for got_var, w in zip((cov[0], cov[4]), want):
                worst_sigma = max(worst_sigma, abs(math.sqrt(got_var) / w - 1.0))
            n_est += 1
    assert worst_pos < 1e-6, worst_pos
    assert n_est >= 50, n_est
    assert worst_sigma < 0.01, worst_sigma

    # node C: map → odom → base_link, two transforms per message at 10 per second of stamps; the
    # chain's displacement is A's map → base_link's (C's origin may be some samples later: compared
    # from C's first stamp on); odom → base_link moves by no more than the flight's speed allows
    ctf = r["ctf"]
    assert abs(len(ctf) - DURATION_S * C_TF_RATE_HZ) <= 1, len(ctf)
    assert all([(p, c) for p, c, _, _ in m] == [("map", "odom"), ("odom", "base_link")] for m in ctf), ctf[:1]
    first = next(m for m in ctf if m[0][2] in tf_by_stamp)
    a0 = tf_by_stamp[first[0][2]].translation
    c0 = [first[0][3].translation.x + first[1][3].translation.x, first[0][3].translation.y + first[1][3].translation.y]
    worst_chain, worst_odom_step, n_chain = 0.0, 0.0, 0
    prev = None
    for m in ctf:
        (_, _, s, mo), (_, _, s2, ob) = m
        assert s == s2 and (mo.rotation.x, mo.rotation.y, mo.rotation.z, mo.rotation.w) == (0.0, 0.0, 0.0, 1.0)
        if s in tf_by_stamp and s >= first[0][2]:
            a = tf_by_stamp[s].translation
            chain = [mo.translation.x + ob.translation.x - c0[0], mo.translation.y + ob.translation.y - c0[1]]
            worst_chain = max(worst_chain, abs(chain[0] - (a.x - a0.x)), abs(chain[1] - (a.y - a0.y)))
            n_chain += 1
        if prev is not None:
            step = math.hypot(ob.translation.x - prev.translation.x, ob.translation.y - prev.translation.y)
            worst_odom_step = max(worst_odom_step, step)
        prev = ob
    assert n_chain >= 0.9 * len(ctf), n_chain
    assert worst_chain < 0.05, worst_chain
    assert worst_odom_step < 300.0 / C_TF_RATE_HZ, worst_odom_step     # < 300 m/s between transforms
    print(f"\n[rclpy tf consumer] /tf: {len(tf)} TFMessage map → base_link ({DURATION_S:.0f} s flight at {RATE_FACTOR:.0f}×, "
          f"tf_rate_hz {TF_RATE_HZ:.0f}: stamps every {sum(steps) / len(steps):.4f} s, {wall_hz:.1f} Hz wall), translation and "
          f"rotation = /nav/odometry's pose at {len(tf)}/{len(tf)} stamps, |‖q‖ − 1| ≤ {worst_norm:.1e}; publishers of /tf "
          f"{r['tf_publishers']} (publish_tf:=false node: none), QoS {tf_qos.group(1)}; /nav/fix {len(fix)}/{r['n_ins']}, lat/lon "
          f"vs /tf ≤ {worst_pos:.1e} m, cov = odometry's, σ vs /nav/error_estimate's dlat/dlon ≤ {100 * worst_sigma:.2f} % over "
          f"{n_est} stamps; odom_frame node: {len(ctf)} map → odom → base_link, chain vs map → base_link ≤ {worst_chain:.2e} m, "
          f"largest odom step {worst_odom_step:.2f} m")
