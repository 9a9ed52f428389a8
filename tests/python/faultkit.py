"""Helpers of the fault-injection tests (test_faults.py, test_autonomous.py): cached flights, one
generic "fly a flight through a fresh node" case on nodekit's one Player (its `edit` duplicates,
drops or changes what it publishes), and `summarise` (what came back, as plain data). The
judges (errors against truth, RMS windows, diagnostics by estimate time) are judges.py's,
re-exported here.

Everything DDS here runs inside `navros.hermetic.run_in_netns` (the test functions call it); the
flights (`navc simulate`, no DDS) are made in the pytest process and handed to the forked child.
"""

from __future__ import annotations

import functools
import json
import math
import os
import tempfile
import time
from typing import Callable, Dict, Iterable, List, Optional, Sequence, Tuple

import navros
import nodekit as nk
from judges import (ERROR, OK, STALE, WARN, diag_summary, diags_between, diags_by_estimate, errors, ival, key,  # noqa: F401
                    last_diag, level_of, rel_t, rolling_rms, truth_and_ins, values, window)

BIG_ERRORS = nk.BIG_ERRORS
Marks = nk.Marks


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


def stamp_of(r: dict) -> float:
    return r["t_s"] if "t_s" in r else r["stamp_s"]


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


# the sensors a fault flight plays (no precession angles: the fault scenarios are GNSS/DISS-aided)
FLY_KINDS = ("ins", "gnss_velocity", "diss")

# the writers keep what the node's readers keep (its qos_depth default): a reliable writer drops
# unacknowledged samples once its history is full, so its depth is how long the node's receive
# path may stall (1 s at the 1 kHz of a 10× replay) before a sample is lost
FLY_DEPTH = 1000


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
        kinds: Iterable[str] = FLY_KINDS, last_ins_stamp: Optional[Tuple[int, int]] = None) -> dict:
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
        player = nk.Player(node, depth=FLY_DEPTH, kinds=FLY_KINDS)
        if setup is not None:
            player.pub.update(setup(node, player.pub) or {})
        assert player.wait_matched(node, col), "node's endpoints never matched:\n" + node_proc.output()
        marks = Marks()
        t0 = time.monotonic()
        sent = player.play(node, records, rate_factor, edit=edit, kinds=kinds, marks=marks)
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
# analysis (pytest process): judges.py (imported above)

def marks(res) -> Marks:
    m = Marks()
    m.t, m.wall = res["marks"]
    return m


def with_stamp(r: dict, t: float) -> dict:
    r = dict(r)
    r["t_s" if "t_s" in r else "stamp_s"] = t
    return r
