#!/usr/bin/env python3
"""The bit-exact replay check (issue 22, ArduPilot's standard): does `navc replay` give, message
for message, what the node published in a recorded flight?

    check_replay.py BAG [--tolerance X] [--out-bag DIR] [--json FILE] [--navc PATH] [NAVC REPLAY ARGS...]
    check_replay.py --compare RECORDED REPLAYED [--tolerance X] [--json FILE]

BAG is a rosbag2 MCAP bag (a directory with metadata.yaml, or one .mcap) with the node's inputs and
its outputs, recorded by scripts/bag_record.py or `ros2 bag record -s mcap` (only the topic names
and the messages' own definitions in the bag are used). The first form replays the bag's inputs
with `navc replay --bag BAG --out-bag OUT` (every other argument, e.g. `--params FILE`, `-p k:=v`,
`--topic /ins/solution=/other`, goes to navc as it is), then compares; `--compare` compares two
bags that exist already.

Compared, message by message in order (the bag's log_time order), every field of
/nav/corrected, /nav/odometry, /nav/error_estimate, /nav/fix, /tf (those the recording has): floats by their bits (NaN == NaN only with the
same bits, -0.0 != 0.0) unless --tolerance X is given (then |a - b| <= X; integers, strings,
booleans and array lengths stay exact). Printed per topic: the counts, and per field that differs
the largest absolute difference, how many messages differ and the first one.

Exit codes: 0 every compared output is bit-identical (or within --tolerance), 1 some differ,
2 bad input (a missing bag, a bag without the output topics, navc failing, bad arguments).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import struct
import subprocess
import sys
import tempfile
from typing import Dict, List, Optional

HERE = os.path.dirname(os.path.realpath(__file__))
ROOT = os.path.dirname(HERE)
OUTPUT_TOPICS = ["/nav/corrected", "/nav/odometry", "/nav/error_estimate", "/nav/fix", "/tf"]
USAGE = ("usage: check_replay.py BAG [--tolerance X] [--out-bag DIR] [--json FILE] [--navc PATH] [NAVC REPLAY ARGS...]\n"
         "       check_replay.py --compare RECORDED REPLAYED [--tolerance X] [--json FILE]")


class InputError(Exception):
    """Bad input: one line for the user, exit code 2."""


# ------------------------------------------------------------------------------------------------
# reading

def read_topics(path: str, topics: List[str]) -> Dict[str, list]:
    """{topic: [message, ...]} in log_time order for each of `topics` the bag has (absent topics
    are left out), decoded with rosbags by the bag's own message definitions (ROS 2 Jazzy's
    standard types behind them)."""
    from pathlib import Path
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise InputError(f"{sys.executable} has no rosbags: run with the project's venv (scripts/jazzy_env.sh) "
                         f"or pip install -r scripts/requirements.txt") from None
    if not os.path.exists(path):
        raise InputError(f"{path}: no such bag")
    out: Dict[str, list] = {}
    try:
        with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
            conns = [c for c in r.connections if c.topic in topics]
            for c in conns:
                out.setdefault(c.topic, [])
            for c, _t, raw in r.messages(connections=conns):
                out[c.topic].append(r.deserialize(raw, c.msgtype))
    except InputError:
        raise
    except Exception as e:  # rosbags' reader errors: not a bag, a truncated file, an unknown type
        raise InputError(f"{path}: cannot read it as a rosbag2 bag: {type(e).__name__}: {e}") from None
    return out


def flatten(msg, prefix: str = ""):
    """(field path, value) of every leaf of a rosbags message, e.g. ("pose.pose.position.x", 1.0),
    ("values[3]", 0.2); a sequence also gives its length as "name.len"."""
    fields = getattr(msg, "__dataclass_fields__", None)
    if fields is not None:
        for name in fields:
            if name == "__msgtype__":
                continue
            yield from flatten(getattr(msg, name), f"{prefix}.{name}" if prefix else name)
        return
    if isinstance(msg, (str, bytes, bool, int, float)) or msg is None:
        yield prefix, msg
        return
    try:
        import numpy as np
        if isinstance(msg, np.generic):
            yield prefix, msg.item()
            return
    except ImportError:
        pass
    seq = list(msg)     # a numpy array of a primitive or a list of messages
    yield f"{prefix}.len", len(seq)
    for i, v in enumerate(seq):
        yield from flatten(v, f"{prefix}[{i}]")


def _bits(x: float) -> int:
    return struct.unpack("<Q", struct.pack("<d", x))[0]


def _ulps(a: float, b: float) -> Optional[int]:
    """Units in the last place between two finite doubles (None if either is not finite)."""
    if not (math.isfinite(a) and math.isfinite(b)):
        return None

    def ordered(x):
        u = _bits(x)
        return u if u < 1 << 63 else (1 << 63) - u   # negative floats below the positives
    return abs(ordered(a) - ordered(b))


# ------------------------------------------------------------------------------------------------
# comparing

class FieldDiff:
    """One field's differences over a topic."""

    def __init__(self):
        self.n = 0
        self.max_abs = 0.0          # largest |a - b| (inf where one side is not finite)
        self.max_ulps = 0
        self.first_index = None
        self.first = None           # (recorded, replayed) at first_index

    def add(self, i, a, b):
        self.n += 1
        if self.first_index is None:
            self.first_index, self.first = i, (a, b)
        if isinstance(a, float) and isinstance(b, float):
            d = abs(a - b) if math.isfinite(a) and math.isfinite(b) else math.inf
            self.max_abs = max(self.max_abs, d)
            u = _ulps(a, b)
            if u is not None:
                self.max_ulps = max(self.max_ulps, u)

    def as_dict(self):
        return {"messages_differing": self.n, "max_abs": self.max_abs, "max_ulps": self.max_ulps,
                "first_index": self.first_index, "first": [_jsonable(v) for v in self.first]}


def _jsonable(v):
    if isinstance(v, float) and not math.isfinite(v):
        return repr(v)
    return v


def _same(a, b, tol: Optional[float]) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        if tol is None:
            return _bits(a) == _bits(b)
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        return a == b or abs(a - b) <= tol
    return type(a) is type(b) and a == b


def _stamp(m) -> Optional[float]:
    h = getattr(m, "header", None)
    return None if h is None else h.stamp.sec + h.stamp.nanosec * 1e-9


def compare_topic(rec: list, rep: list, tol: Optional[float]) -> dict:
    """Message i of the recording against message i of the replay, every field."""
    diffs: Dict[str, FieldDiff] = {}
    first_msg = None
    n_fields = 0
    for i, (a, b) in enumerate(zip(rec, rep)):
        fa, fb = dict(flatten(a)), dict(flatten(b))
        n_fields = max(n_fields, len(fa))
        bad = []
        for k in list(fa) + [k for k in fb if k not in fa]:
            va, vb = fa.get(k, "<absent>"), fb.get(k, "<absent>")
            if not _same(va, vb, tol):
                diffs.setdefault(k, FieldDiff()).add(i, va, vb)
                bad.append(k)
        if bad and first_msg is None:
            first_msg = {"index": i, "stamp_recorded": _stamp(a), "stamp_replayed": _stamp(b), "fields": bad}
    return {"recorded": len(rec), "replayed": len(rep), "compared": min(len(rec), len(rep)), "fields_per_message": n_fields,
            "fields": {k: d.as_dict() for k, d in diffs.items()}, "first_differing_message": first_msg,
            "identical": not diffs and len(rec) == len(rep)}


def compare_bags(recorded: str, replayed: str, tol: Optional[float] = None, topics=OUTPUT_TOPICS) -> dict:
    """The whole report: every topic of `topics` the recording has, against the replay."""
    rec = read_topics(recorded, topics)
    if not any(rec.get(t) for t in topics):
        raise InputError(f"{recorded}: no recorded outputs to compare (none of {', '.join(topics)} has a message)")
    rep = read_topics(replayed, topics)
    report = {"recorded_bag": recorded, "replayed_bag": replayed, "tolerance": tol, "topics": {}, "not_recorded": []}
    for t in topics:
        if t not in rec:
            report["not_recorded"].append(t)
            continue
        r = compare_topic(rec[t], rep.get(t, []), tol)
        r["in_replay"] = t in rep
        report["topics"][t] = r
    report["ok"] = all(r["identical"] for r in report["topics"].values())
    return report


def _fmt(v) -> str:
    return repr(v) if isinstance(v, float) else json.dumps(v) if isinstance(v, str) else str(v)


def print_report(report: dict, out=sys.stdout) -> None:
    tol = report["tolerance"]
    what = "bit-identical" if tol is None else f"within {tol!r}"
    for t, r in report["topics"].items():
        state = "identical" if r["identical"] else "DIFFERENT"
        print(f"{t}: recorded {r['recorded']}, replayed {r['replayed']}{'' if r['in_replay'] else ' (topic absent from the replay)'}; "
              f"{r['compared']} messages x {r['fields_per_message']} fields compared: {state}", file=out)
        if r["recorded"] != r["replayed"]:
            print(f"  counts differ by {r['replayed'] - r['recorded']:+d} (replay - recording)", file=out)
        for k, d in r["fields"].items():
            a, b = d["first"]
            extra = f", {d['max_ulps']} ulp" if d["max_ulps"] else ""
            print(f"  {k}: largest |diff| {d['max_abs']:.6g}{extra} in {d['messages_differing']} messages; first at #{d['first_index']}: "
                  f"recorded {_fmt(a)}, replayed {_fmt(b)}", file=out)
        f = r["first_differing_message"]
        if f is not None:
            shown = ", ".join(f["fields"][:8]) + (f" and {len(f['fields']) - 8} more" if len(f["fields"]) > 8 else "")
            print(f"  first differing message: #{f['index']} (stamp {f['stamp_recorded']!r} recorded, {f['stamp_replayed']!r} replayed): {shown}",
                  file=out)
    for t in report["not_recorded"]:
        print(f"{t}: not in the recording (not compared)", file=out)
    print(f"check_replay: {'OK: every compared output is ' + what if report['ok'] else 'FAIL: the replay is not ' + what + ' to the recording'}",
          file=out)


# ------------------------------------------------------------------------------------------------
# replaying

def find_navc(explicit: Optional[str]) -> str:
    for cand in (explicit, os.environ.get("NAVC_BIN"), os.path.join(ROOT, "target", "release", "navc"), shutil.which("navc")):
        if cand and os.path.isfile(cand) and os.access(cand, os.X_OK):
            return cand
    raise InputError("no navc binary (give --navc PATH, set NAVC_BIN, or build it: cargo build --release --bin navc)")


def has_bag_replay(navc: str) -> bool:
    """`navc replay --help` lists --bag (a navc with issue 22's bag replay)."""
    p = subprocess.run([navc, "replay", "--help"], capture_output=True, text=True)
    return "--bag" in p.stdout


def replay(navc: str, bag: str, out_bag: str, extra: List[str]) -> None:
    if not has_bag_replay(navc):
        raise InputError(f"{navc} has no `navc replay --bag` (build a navc with the rosbag2 replay of issue 22)")
    # --no-flush: end as the node ends (what is inside the fusion horizon at the end stays unfused)
    p = subprocess.run([navc, "replay", "--bag", bag, "--no-flush", "--out-bag", out_bag, *extra], capture_output=True, text=True)
    if p.returncode != 0:
        lines = [ln for ln in (p.stderr or p.stdout).splitlines() if ln.strip()]
        raise InputError(f"navc replay failed (exit {p.returncode}): {lines[-1] if lines else 'no message'}")


# ------------------------------------------------------------------------------------------------
def _parse(argv: List[str]) -> dict:
    a = {"bag": None, "compare": None, "tolerance": None, "out_bag": None, "json": None, "navc": None, "extra": []}
    i = 0

    def value(opt):
        nonlocal i
        if i + 1 >= len(argv):
            raise InputError(f"{opt} needs a value\n{USAGE}")
        i += 1
        return argv[i]
    while i < len(argv):
        x = argv[i]
        if x in ("-h", "--help"):
            print(__doc__)
            sys.exit(0)
        elif x == "--tolerance":
            v = value(x)
            try:
                a["tolerance"] = float(v)
            except ValueError:
                raise InputError(f"--tolerance {v!r}: not a number") from None
            if not a["tolerance"] >= 0:
                raise InputError(f"--tolerance {v!r}: must be >= 0")
        elif x == "--out-bag":
            a["out_bag"] = value(x)
        elif x == "--json":
            a["json"] = value(x)
        elif x == "--navc":
            a["navc"] = value(x)
        elif x == "--compare":
            rec = value(x)
            a["compare"] = (rec, value(x))
        elif a["bag"] is None and a["compare"] is None and not x.startswith("-"):
            a["bag"] = x
        else:
            a["extra"].append(x)
        i += 1
    if a["compare"] is not None:
        if a["bag"] is not None or a["extra"]:
            raise InputError(f"--compare takes two bags and no navc arguments (got {[a['bag'], *a['extra']]})\n{USAGE}")
    elif a["bag"] is None:
        raise InputError(f"no bag given\n{USAGE}")
    return a


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    tmp = None
    try:
        a = _parse(argv)
        if a["compare"] is not None:
            recorded, replayed = a["compare"]
            if not os.path.exists(replayed):
                raise InputError(f"{replayed}: no such bag")
        else:
            recorded = a["bag"]
            if not os.path.exists(recorded):
                raise InputError(f"{recorded}: no such bag")
            # the recording must have outputs before the replay is worth running
            if not any(read_topics(recorded, OUTPUT_TOPICS).values()):
                raise InputError(f"{recorded}: no recorded outputs to compare (none of {', '.join(OUTPUT_TOPICS)} has a message)")
            navc = find_navc(a["navc"])
            if a["out_bag"] is not None:
                replayed = a["out_bag"]
                if os.path.exists(replayed):
                    raise InputError(f"--out-bag {replayed} exists; give a new path")
            else:
                tmp = tempfile.mkdtemp(prefix="check_replay-")
                replayed = os.path.join(tmp, "replay")
            replay(navc, recorded, replayed, a["extra"])
        report = compare_bags(recorded, replayed, a["tolerance"])
    except InputError as e:
        print(f"check_replay: {e}", file=sys.stderr)
        return 2
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    print_report(report)
    if a["json"]:
        with open(a["json"], "w", encoding="utf-8") as f:
            json.dump(report, f, indent=1)
    return 0 if report["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
