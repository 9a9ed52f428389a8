"""Helpers of the fault-injection tests (test_faults.py): cached flights, a player that can edit,
duplicate or drop what it publishes, one generic "fly a flight through the node" case, and the
analysis of what came back (velocity errors against truth, /diagnostics by status).

Everything DDS here runs inside `navros.hermetic.run_in_netns` (the test functions call it); the
flights (`navc simulate`, no DDS) are made in the pytest process and handed to the forked child.
"""

from __future__ import annotations

import bisect
import functools
import json
import math
import os
import tempfile
import time
from typing import Callable, Dict, Iterable, List, Optional, Sequence, Tuple

import navros
import nodekit as nk

# a visible INS error (as test_node.BIG_ERRORS): initial velocity error and misalignment
BIG_ERRORS = {"ins_errors": {"initial_velocity_error_mps": [0.8, -0.6], "initial_angles_rad": [3e-4, -2e-4, 2e-3]}}

OK, WARN, ERROR, STALE = 0, 1, 2, 3


# ------------------------------------------------------------------------------------------------
# binaries and flights (pytest process)

def wait_for_binaries(names=("navc", "nav_correction_node", "platform_sim")) -> None:
    """The binaries must be built (scripts/test.sh builds them): say which one is missing."""
    missing = [n for n in names if not os.path.exists(os.path.join(nk.BIN_DIR, n))]
    if missing:
        raise RuntimeError(f"{missing} missing under {nk.BIN_DIR}: build them (cargo build --release)")


@functools.lru_cache(maxsize=None)
def _flight(duration_s: float, overrides_json: str, scenario: str) -> Tuple[dict, ...]:
    wait_for_binaries(("navc",))
    return tuple(nk.read_log(nk.simulate(duration_s, json.loads(overrides_json), scenario)))


def flight(duration_s: float, overrides: Optional[dict] = None, scenario: str = "manoeuvres") -> Tuple[dict, ...]:
    """Simulator records of a flight (cached per process; treat the records as read-only)."""
    return _flight(float(duration_s), json.dumps(overrides or {}, sort_keys=True), scenario)


def key(t: float) -> float:
    """Sample key of a stamp: the log's INS/truth grid is 10 ms."""
    return round(t, 3)


def stamp_of(r: dict) -> float:
    return r["t_s"] if "t_s" in r else r["stamp_s"]


def truth_and_ins(records) -> Tuple[Dict[float, list], Dict[float, list]]:
    truth = {key(r["nav"]["t_s"]): r["nav"]["vel_enu_mps"][:2] for r in records if r["kind"] == "truth"}
    ins = {key(r["t_s"]): r["vel_enu_mps"][:2] for r in records if r["kind"] == "ins"}
    return truth, ins


def params_file(params: dict) -> str:
    """A ROS 2 parameter file for nav_correction_node (YAML null stays null)."""
    import yaml
    f = tempfile.NamedTemporaryFile("w", prefix="navc-faults-", suffix=".yaml", delete=False)
    yaml.safe_dump({"nav_correction_node": {"ros__parameters": params}}, f)
    f.close()
    return f.name


# ------------------------------------------------------------------------------------------------
# inside the network namespace

def start_node(params: Optional[dict] = None, extra: Sequence[str] = (), diag_period_s: Optional[float] = 0.5) -> nk.NodeProcess:
    args: List[str] = []
    if diag_period_s is not None:
        args += ["-p", f"diagnostics_period_s:={diag_period_s}"]
    if params:
        args += ["--params-file", params_file(params)]
    return nk.NodeProcess("nav_correction_node", [*args, *extra])


SENSOR_TYPES = {
    "ins": ("nav_correction_msgs/msg/InsSolution", "/ins/solution"),
    "gnss_velocity": ("geometry_msgs/msg/TwistWithCovarianceStamped", "/gnss/velocity"),
    "diss": ("nav_correction_msgs/msg/DopplerVelocity", "/doppler/velocity"),
}

BUILD = {"ins": nk.ins_msg, "gnss_velocity": nk.gnss_msg, "diss": nk.diss_msg}


# the writers keep what the node's readers keep (its qos_depth default): a reliable writer drops
# unacknowledged samples once its history is full, so its depth is how long the node's receive
# path may stall (1 s at the 1 kHz of a 10× replay) before a sample is lost
def sensor_pubs(node, depth: int = 1000, kinds: Iterable[str] = ("ins", "gnss_velocity", "diss")) -> dict:
    return {k: node.create_publisher(SENSOR_TYPES[k][0], SENSOR_TYPES[k][1], qos_depth=depth) for k in kinds}


def wait_matched(node, pubs: dict, col: Optional[nk.Collector] = None, timeout_s: float = 15.0) -> bool:
    """Every sensor publisher sees the node's subscription and every collector subscription a publisher."""
    subs = col.subs if col is not None else []
    return navros.spin_until(node, lambda: all(p.get_subscription_count() > 0 for p in pubs.values())
                             and all(s.get_publisher_count() > 0 for s in subs), timeout_s)


def message(r: dict):
    return BUILD[r["kind"]](r)


class Marks:
    """System time (time.time(), the clock the node stamps /diagnostics with when use_sim_time is
    false) at which the player published the record of each log time (INS only)."""

    def __init__(self):
        self.t: List[float] = []
        self.wall: List[float] = []

    def add(self, t: float, wall: float):
        self.t.append(t)
        self.wall.append(wall)

    def wall_at(self, t: float) -> float:
        i = bisect.bisect_left(self.t, t)
        return self.wall[min(i, len(self.wall) - 1)]

    def as_lists(self):
        return list(self.t), list(self.wall)


def play(node, pubs: dict, records, rate_factor: float, edit: Optional[Callable] = None, t_from: float = -1.0, t_to: float = 1e18,
         kinds: Iterable[str] = ("ins", "gnss_velocity", "diss"), marks: Optional[Marks] = None, sent: Optional[dict] = None) -> dict:
    """nodekit.play_records with the sensor publishers of `sensor_pubs`; `marks` records the
    system time at which each INS record went out."""
    before = (lambda k, t: marks.add(t, time.time()) if k == "ins" else None) if marks is not None else None
    return nk.play_records(node, pubs, records, rate_factor, edit=edit, t_from=t_from, t_to=t_to, kinds=kinds, sent=sent,
                           build=message, before_publish=before)


level_of = nk.level_of


def diag_summary(arr) -> Dict[str, tuple]:
    """{status name after "node: ": (level, message, {key: value})}"""
    out = {}
    for s in arr.status:
        name = s.name.split(": ", 1)[-1]
        out[name] = (level_of(s), s.message, {kv.key: kv.value for kv in s.values})
    return out


def summarise(col: nk.Collector) -> dict:
    """Plain data (picklable) of what the collector got."""
    res = {}
    if "/nav/corrected" in col.msgs:
        res["cor"] = [(w, m.header.stamp.sec, m.header.stamp.nanosec, m.velocity.x, m.velocity.y, m.velocity.z, m.mode)
                      for w, m in col.msgs["/nav/corrected"]]
    if "/nav/odometry" in col.msgs:
        res["odo"] = [(w, m.header.stamp.sec, m.header.stamp.nanosec, m.twist.twist.linear.x, m.twist.twist.linear.y,
                       m.twist.twist.linear.z) for w, m in col.msgs["/nav/odometry"]]
    if "/nav/error_estimate" in col.msgs:
        # (wall, stamp, source, accepted, gated, nis, mode, σ dvx, σ dvy)
        res["est"] = [(w, nk.stamp_of(m), m.source, bool(m.accepted), bool(m.gated), m.nis, m.mode, m.std_devs[0], m.std_devs[1])
                      for w, m in col.msgs["/nav/error_estimate"]]
    if "/diagnostics" in col.msgs:
        # by the report's header stamp: when the node made it (its system clock; arrival in the
        # probe can lag while the player is busy publishing)
        res["diag"] = [(nk.stamp_of(m), diag_summary(m)) for _, m in col.msgs["/diagnostics"]]
    return res


OUT_TOPICS = {"cor": "/nav/corrected", "odo": "/nav/odometry", "est": "/nav/error_estimate", "diag": "/diagnostics"}


@nk.reaped
def fly(records, rate_factor: float, *, params: Optional[dict] = None, extra_args: Sequence[str] = (), edit: Optional[Callable] = None,
        setup: Optional[Callable] = None, outputs: Sequence[str] = ("cor", "est", "diag"), diag_period_s: float = 0.5,
        kinds: Iterable[str] = ("ins", "gnss_velocity", "diss"), last_ins_stamp: Optional[Tuple[int, int]] = None) -> dict:
    """One flight through a fresh node: start it, wait until every endpoint matched, play the
    records (through `edit`), wait for the corrected output of the last INS and two more
    /diagnostics, stop the node with SIGINT. `setup(node, pubs)` may add publishers (keys for
    `edit`). Returns plain data: outputs (see `summarise`), the INS publish marks, what was sent,
    the node's log, its SIGINT exit time."""
    node_proc = start_node(params, extra_args, diag_period_s)
    navros.init()
    try:
        node = navros.create_node("probe")
        col = nk.Collector(node, {OUT_TOPICS[o]: nk.OUTPUTS[OUT_TOPICS[o]] for o in outputs}, depth=1000)
        pubs = sensor_pubs(node)
        if setup is not None:
            pubs.update(setup(node, pubs) or {})
        assert wait_matched(node, pubs, col), "node's endpoints never matched:\n" + node_proc.output()
        marks = Marks()
        t0 = time.monotonic()
        sent = play(node, pubs, records, rate_factor, edit=edit, kinds=kinds, marks=marks)
        play_wall = time.monotonic() - t0
        if last_ins_stamp is None:
            last = [r for r in records if r["kind"] == "ins"][-1]
            tm = nk.time_msg(last["t_s"])
            last_ins_stamp = (tm.sec, tm.nanosec)
        cor = col.msgs.get("/nav/corrected")
        if cor is not None:
            got_last = navros.spin_until(node, lambda: bool(cor) and (cor[-1][1].header.stamp.sec, cor[-1][1].header.stamp.nanosec)
                                         == last_ins_stamp, 5.0)
        else:
            got_last = None
        if "diag" in outputs:
            nk.wait_fresh_diagnostics(node, col, 4 * diag_period_s + 2.0)
        alive = node_proc.alive()
        stop_s = node_proc.stop()
    finally:
        navros.shutdown()
    res = summarise(col)
    res.update(marks=marks.as_lists(), sent=sent, log=node_proc.output(), stop_s=stop_s, alive=alive, play_wall=play_wall,
               got_last=got_last, rc=node_proc.proc.returncode)
    return res


# ------------------------------------------------------------------------------------------------
# analysis (pytest process)

def rel_t(sec: int, nanosec: int, shift_s: int = 0) -> float:
    return (sec - shift_s) + nanosec * 1e-9


def errors(cor_rows, truth, ins, shift_of: Optional[Callable[[int], int]] = None) -> List[tuple]:
    """Per corrected sample with truth: (t, raw ex, raw ey, corrected ex, corrected ey, mode, wall).
    `shift_of(sec)` gives the integer stamp shift to undo (a shifted time base)."""
    out = []
    for w, sec, ns, vx, vy, _vz, mode in cor_rows:
        t = key(rel_t(sec, ns, shift_of(sec) if shift_of else 0))
        if t not in truth or t not in ins:
            continue
        tv, iv = truth[t], ins[t]
        out.append((t, iv[0] - tv[0], iv[1] - tv[1], vx - tv[0], vy - tv[1], mode, w))
    return out


def window(errs, t0: float, t1: float = 1e18) -> dict:
    """RMS per axis (as test_node: sqrt((Σ ex² + ey²) / 2n)) and peak horizontal |error| of raw INS
    and corrected over log time [t0, t1)."""
    sel = [e for e in errs if t0 <= e[0] < t1]
    n = len(sel)
    if n == 0:
        return dict(n=0, raw=float("nan"), cor=float("nan"), raw_peak=float("nan"), cor_peak=float("nan"), t_peak=float("nan"))
    raw = math.sqrt(sum(e[1] ** 2 + e[2] ** 2 for e in sel) / (2 * n))
    cor = math.sqrt(sum(e[3] ** 2 + e[4] ** 2 for e in sel) / (2 * n))
    peaks = [math.hypot(e[3], e[4]) for e in sel]
    i = max(range(n), key=lambda j: peaks[j])
    return dict(n=n, raw=raw, cor=cor, raw_peak=max(math.hypot(e[1], e[2]) for e in sel), cor_peak=peaks[i], t_peak=sel[i][0])


def rolling_rms(errs, t0: float, t1: float, width_s: float = 1.0) -> Tuple[float, float]:
    """The largest corrected RMS (per axis) over windows of `width_s` log time in [t0, t1), and
    the window's start: "the error stays below x" judged on 1 s of samples, not on single ones."""
    sel = [e for e in errs if t0 <= e[0] < t1]
    worst, at = 0.0, float("nan")
    j = 0
    s = 0.0
    for i, e in enumerate(sel):
        s += e[3] ** 2 + e[4] ** 2
        while sel[j][0] <= e[0] - width_s:
            s -= sel[j][3] ** 2 + sel[j][4] ** 2
            j += 1
        n = i - j + 1
        if e[0] - sel[0][0] >= width_s * 0.99 and n > 0:
            v = math.sqrt(max(s, 0.0) / (2 * n))
            if v > worst:
                worst, at = v, sel[j][0]
    return worst, at


def last_diag(res) -> Dict[str, tuple]:
    assert res["diag"], "no /diagnostics received"
    return res["diag"][-1][1]


def values(res, name: str) -> Dict[str, str]:
    return last_diag(res)[name][2]


def ival(res, name: str, k: str) -> int:
    return int(values(res, name)[k])


def diags_between(res, wall0: float, wall1: float) -> List[Dict[str, tuple]]:
    """The /diagnostics reports the node made between two system times (see Marks)."""
    return [d for w, d in res["diag"] if wall0 <= w <= wall1]


def diags_by_estimate(res, t0: float, t1: float) -> List[Dict[str, tuple]]:
    """The /diagnostics reports whose filter status speaks of estimator time [t0, t1] (its
    `estimate_time_s`). Selecting by the node's own stamp, not by wall clock, keeps a window
    right when the node runs behind the player on a loaded machine (a report made 0.2 s of wall
    after an INS went out may still describe the second before it)."""
    out = []
    for _, d in res["diag"]:
        f = d.get("filter")
        if f is not None and t0 <= float(f[2]["estimate_time_s"]) <= t1:
            out.append(d)
    return out


def marks(res) -> Marks:
    m = Marks()
    m.t, m.wall = res["marks"]
    return m


def with_stamp(r: dict, t: float) -> dict:
    r = dict(r)
    r["t_s" if "t_s" in r else "stamp_s"] = t
    return r
