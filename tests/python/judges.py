"""The judges of the node tests, in one place: errors against truth, RMS windows and rolling RMS,
diagnostics by status, by system time and by estimate time, stamp-grid gaps.

Pure Python on plain data or received messages (no DDS): a test's child returns what it got
(faultkit.summarise, or messages judged in the child), the pytest process judges it.
"""

from __future__ import annotations

import math
from typing import Callable, Dict, List, Optional, Tuple

OK, WARN, ERROR, STALE = 0, 1, 2, 3


def stamp_of(msg) -> float:
    """A message's header stamp in seconds."""
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def key(t: float) -> float:
    """Sample key of a stamp: the log's INS/truth grid is 10 ms."""
    return round(t, 3)


def rel_t(sec: int, nanosec: int, shift_s: int = 0) -> float:
    return (sec - shift_s) + nanosec * 1e-9


# ------------------------------------------------------------------------------------------------
# errors against truth

def truth_and_ins(records, digits: int = 3, axes: int = 2) -> Tuple[Dict[float, list], Dict[float, list]]:
    """{stamp rounded to `digits`: the first `axes` ENU velocity components} of the simulator
    log's truth and INS records."""
    truth = {round(r["nav"]["t_s"], digits): r["nav"]["vel_enu_mps"][:axes] for r in records if r["kind"] == "truth"}
    ins = {round(r["t_s"], digits): r["vel_enu_mps"][:axes] for r in records if r["kind"] == "ins"}
    return truth, ins


def horizontal_errors(corrected: list, ins_by_stamp: Dict[float, list], truth_by_stamp: Dict[float, list], settle_s: float,
                      digits: int = 6):
    """RMS horizontal velocity error (per axis) of raw INS and of the node's output (received
    (arrival, CorrectedNavigation) pairs) against truth, by stamp, from `settle_s` on."""
    raw = cor = 0.0
    n = 0
    for _, m in corrected:
        t = round(stamp_of(m), digits)
        if t < settle_s or t not in truth_by_stamp or t not in ins_by_stamp:
            continue
        tv, iv = truth_by_stamp[t], ins_by_stamp[t]
        raw += (iv[0] - tv[0]) ** 2 + (iv[1] - tv[1]) ** 2
        cor += (m.velocity.x - tv[0]) ** 2 + (m.velocity.y - tv[1]) ** 2
        n += 1
    if n == 0:
        return float("nan"), float("nan"), 0
    return math.sqrt(raw / (2 * n)), math.sqrt(cor / (2 * n)), n


def errors(cor_rows, truth, ins, shift_of: Optional[Callable[[int], int]] = None) -> List[tuple]:
    """Per corrected sample with truth (rows of faultkit.summarise): (t, raw ex, raw ey,
    corrected ex, corrected ey, mode, wall). `shift_of(sec)` gives the integer stamp shift to
    undo (a shifted time base)."""
    out = []
    for w, sec, ns, vx, vy, _vz, mode in cor_rows:
        t = key(rel_t(sec, ns, shift_of(sec) if shift_of else 0))
        if t not in truth or t not in ins:
            continue
        tv, iv = truth[t], ins[t]
        out.append((t, iv[0] - tv[0], iv[1] - tv[1], vx - tv[0], vy - tv[1], mode, w))
    return out


def window(errs, t0: float, t1: float = 1e18) -> dict:
    """RMS per axis (sqrt((Σ ex² + ey²) / 2n)) and peak horizontal |error| of raw INS and
    corrected over log time [t0, t1)."""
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


def gaps(stamps, t0: float, step_s: float, t1: float, tol_s: float = 1e-3) -> List[tuple]:
    """The runs of a regular stamp grid t0, t0+step, … ≤ t1 that are missing from `stamps`, as
    (first, last, count): a loss report says whether it was the start (a late match) or mid-stream."""
    have = sorted(stamps)
    out, i = [], 0
    n = int(math.floor((t1 - t0) / step_s + tol_s)) + 1
    run = None
    for k in range(n):
        t = t0 + k * step_s
        while i < len(have) and have[i] < t - tol_s:
            i += 1
        if i < len(have) and abs(have[i] - t) <= tol_s:
            if run:
                out.append(tuple(run))
                run = None
        elif run:
            run[1], run[2] = t, run[2] + 1
        else:
            run = [t, t, 1]
    if run:
        out.append(tuple(run))
    return out


# ------------------------------------------------------------------------------------------------
# diagnostics

def level_of(s) -> int:
    """A DiagnosticStatus level as int (real rclpy gives the byte field as bytes)."""
    lv = s.level
    return lv[0] if isinstance(lv, (bytes, bytearray)) else int(lv)


def diag_values(arr, name_suffix: str) -> Dict[str, str]:
    """{key: value} of the status of a received DiagnosticArray whose name ends in `name_suffix`."""
    for s in arr.status:
        if s.name.endswith(name_suffix):
            return {kv.key: kv.value for kv in s.values}
    raise KeyError(f"no diagnostics status ending in {name_suffix!r}: {[s.name for s in arr.status]}")


def diag_summary(arr) -> Dict[str, tuple]:
    """{status name after "node: ": (level, message, {key: value})} of a DiagnosticArray."""
    out = {}
    for s in arr.status:
        name = s.name.split(": ", 1)[-1]
        out[name] = (level_of(s), s.message, {kv.key: kv.value for kv in s.values})
    return out


# on faultkit.summarise's plain data: res["diag"] = [(report stamp, diag_summary), ...]

def last_diag(res) -> Dict[str, tuple]:
    assert res["diag"], "no /diagnostics received"
    return res["diag"][-1][1]


def values(res, name: str) -> Dict[str, str]:
    return last_diag(res)[name][2]


def ival(res, name: str, k: str) -> int:
    return int(values(res, name)[k])


def diags_between(res, wall0: float, wall1: float) -> List[Dict[str, tuple]]:
    """The /diagnostics reports the node made between two system times (see nodekit.Marks)."""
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
