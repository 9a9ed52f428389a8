#!/usr/bin/env python3
"""The demo's scorer: launch platform_sim + nav_correction_node, watch them over DDS, judge the result.

What it does (scripts/demo.sh runs it inside a private network namespace when it can):
  1. joins DDS through navros (Cyclone backend, loopback-pinned) and subscribes to /nav/corrected,
     /nav/error_estimate, /diagnostics and /sim/truth;
  2. starts the launch description config/launch/demo.yaml with navros.launch (node + simulator,
     parameter file config/demo.yaml: manoeuvres, 20x, sim time);
  3. once the node's publishers are seen, subscribes to /ins/solution too (the simulator starts
     playing when /ins/solution has its first subscriber, and that should be the node);
  4. matches INS and corrected samples (100 Hz) to truth (10 Hz) by header stamp (within 1 ms) and
     prints a table line about every 10 s of sim time;
  5. records every message it receives (/nav/corrected, /nav/error_estimate, /sim/truth,
     /ins/solution, /diagnostics) to demo_out/received.jsonl, one `{"topic", "t_rx_ns", "msg"}` per
     line, the message's fields as in its .msg;
  6. when the simulator exits (scenario end) the launcher SIGINTs the node; we drain, print the
     summary, write demo_out/summary.json, and draw demo_out/report.html with
     `navc plot --messages demo_out/received.jsonl` (figures of what the node published).
Ctrl-C (or SIGTERM) stops everything the same way and still prints the partial summary.

Exit status: 0 when the corrected horizontal-velocity RMS (after the settle time) is below the raw
INS one; 1 when it is not; 2 when the run produced nothing to judge (no data, a node died, time-out);
130 when interrupted.

    python3 scripts/demo_monitor.py [--duration S] [--estimator kalman|adaptive|jazwinski|bank] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from typing import Dict, List, Optional

HERE = os.path.dirname(os.path.realpath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, HERE)
os.environ.setdefault("NAVROS_BACKEND", "cyclonedds")

import navros  # noqa: E402
from navros import launch as navlaunch  # noqa: E402
from navros.msgutil import message_to_ordereddict  # noqa: E402

# ---------------------------------------------------------------------------------------------
# matching and statistics


def stamp_ms(header) -> int:
    """Header stamp as integer milliseconds (the matching key)."""
    return int(header.stamp.sec) * 1000 + int(round(int(header.stamp.nanosec) / 1e6))


class Matcher:
    """Joins INS and corrected samples to truth samples with the same stamp (±1 ms).

    Truth (10 Hz) is a subset of the INS/corrected stamps (100 Hz). Samples wait in `pending`
    until their partners arrive; what cannot match any more (older than KEEP_MS of sim time behind
    the newest truth: 1 s of wall time at 20x, so one topic's backlog cannot cost matches) is
    dropped and counted. Pruning runs every PRUNE_MS of sim time.
    """

    KEEP_MS = 20000
    PRUNE_MS = 5000

    def __init__(self):
        self.truth: Dict[int, dict] = {}
        self.pending: Dict[str, Dict[int, tuple]] = {"ins": {}, "cor": {}}
        self.matched: List[dict] = []
        self.newest_truth = None
        self.next_prune = 0
        self.unmatched_truth = 0
        self.unmatched_examples: List[tuple] = []

    def _find_truth(self, k: int) -> Optional[int]:
        for kk in (k, k - 1, k + 1):
            if kk in self.truth:
                return kk
        return None

    def _complete(self, k: int) -> Optional[dict]:
        r = self.truth[k]
        if "ins" in r and "cor" in r:
            del self.truth[k]
            self.matched.append(r)
            return r
        return None

    def add_truth(self, k: int, rec: dict) -> Optional[dict]:
        self.truth[k] = rec
        for kind in ("ins", "cor"):
            for kk in (k, k - 1, k + 1):
                v = self.pending[kind].pop(kk, None)
                if v is not None:
                    rec[kind] = v
                    break
        if self.newest_truth is None or k > self.newest_truth:
            self.newest_truth = k
            if k >= self.next_prune:
                self.next_prune = k + self.PRUNE_MS
                self._prune()
        return self._complete(k)

    def add(self, kind: str, k: int, value: tuple) -> Optional[dict]:
        tk = self._find_truth(k)
        if tk is None:
            if self.newest_truth is None or k > self.newest_truth - self.KEEP_MS:
                self.pending[kind][k] = value
            return None
        self.truth[tk][kind] = value
        return self._complete(tk)

    def _prune(self):
        limit = self.newest_truth - self.KEEP_MS
        for kind, d in self.pending.items():
            old = [k for k in d if k < limit]
            for k in old:
                del d[k]
        old = [k for k in self.truth if k < limit]
        for k in old:
            r = self.truth.pop(k)
            self.unmatched_truth += 1
            if len(self.unmatched_examples) < 10:
                self.unmatched_examples.append((k, sorted(x for x in ("ins", "cor") if x in r)))


def clean(v):
    """JSON-safe copy: NaN/Inf -> None (json would write bare NaN)."""
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [clean(x) for x in v]
    return v


def show_path(p: str) -> str:
    """Relative to the repository when inside it, else absolute."""
    p = os.path.abspath(p)
    return os.path.relpath(p, REPO) if p.startswith(REPO + os.sep) else p


def rms(xs):
    return math.sqrt(sum(x * x for x in xs) / len(xs)) if xs else float("nan")


# ---------------------------------------------------------------------------------------------
# fast decoding of the two 2 kHz topics


class _NS:
    def __init__(self, **kw):
        self.__dict__.update(kw)


def _fast_decoder(cls, tail: str):
    """A replacement for cls.deserialize that reads only what the monitor uses.

    Why: pycyclonedds's generic deserializer costs ~120-190 µs per InsSolution/CorrectedNavigation
    here, which made this monitor the largest CPU user of the demo (2 x 2000 msg/s at 20x) and
    perturbed the system it measures. XCDR1 of these types is fixed by the .msg: Header
    (int32 sec, uint32 nanosec, string frame_id), then for CorrectedNavigation a string `mode`,
    then float64s. Every field is read (the recorder writes whole messages): tail 'ins':
    latitude, longitude, altitude, velocity, specific_force, roll, pitch, yaw, platform_rate;
    'cor': latitude, longitude, altitude, velocity, roll, pitch, yaw, velocity_covariance[4].
    """
    import struct

    def decode(data, has_header=True, use_version_2=None):
        buf = memoryview(data)
        base = 4 if has_header else 0
        e = "<" if (not has_header or buf[1] & 1) else ">"
        sec, nsec, n = struct.unpack_from(e + "iII", buf, base)
        frame_id = bytes(buf[base + 12: base + 12 + max(0, n - 1)]).decode("utf-8")
        pos = 12 + n
        mode = None
        if tail == "cor":
            pos = (pos + 3) & ~3
            (m,) = struct.unpack_from(e + "I", buf, base + pos)
            mode = bytes(buf[base + pos + 4: base + pos + 4 + m - 1]).decode("utf-8")
            pos += 4 + m
        pos = (pos + 7) & ~7
        obj = object.__new__(cls)
        obj.header = _NS(stamp=_NS(sec=sec, nanosec=nsec), frame_id=frame_id)
        if tail == "ins":
            vals = struct.unpack_from(e + "15d", buf, base + pos)
            obj.specific_force = _NS(x=vals[6], y=vals[7], z=vals[8])
            obj.roll, obj.pitch, obj.yaw = vals[9:12]
            obj.platform_rate = _NS(x=vals[12], y=vals[13], z=vals[14])
        else:
            vals = struct.unpack_from(e + "13d", buf, base + pos)
            obj.mode = mode
            obj.roll, obj.pitch, obj.yaw = vals[6:9]
            obj.velocity_covariance = list(vals[9:13])
        obj.latitude, obj.longitude, obj.altitude = vals[0:3]
        obj.velocity = _NS(x=vals[3], y=vals[4], z=vals[5])
        return obj

    return decode


def install_fast_decoders(Ins, Cor) -> bool:
    """Install the fast decoders after checking them against the generic one; False if they differ."""
    V3 = navros.get_message("geometry_msgs/msg/Vector3")
    ins = Ins(latitude=0.97, longitude=0.65, altitude=6000.0,
              velocity=V3(x=1.25, y=-220.5, z=0.125), specific_force=V3(x=0.5, y=-0.25, z=9.75),
              roll=0.1, pitch=-0.2, yaw=1.5, platform_rate=V3(x=1e-5, y=-2e-5, z=3e-5))
    ins.header.stamp.sec, ins.header.stamp.nanosec, ins.header.frame_id = 123, 450000000, "map"
    cor = Cor(mode="gnss_diss", latitude=0.96, longitude=0.66, altitude=5000.0,
              velocity=V3(x=-3.5, y=219.75, z=-0.5), roll=0.3, pitch=0.05, yaw=-2.5,
              velocity_covariance=[1e-4, 2e-6, 2e-6, 3e-4])
    cor.header.stamp.sec, cor.header.stamp.nanosec, cor.header.frame_id = 7, 10000000, "mapx"
    fi, fc = _fast_decoder(Ins, "ins"), _fast_decoder(Cor, "cor")
    try:
        for msg, f in ((ins, fi), (cor, fc)):
            data = msg.serialize(use_version_2=False)
            a, b = type(msg).deserialize(data), f(data)
            # every field, compared through what the recorder writes
            same = ins_json(a) == ins_json(b) if isinstance(msg, Ins) else cor_json(a) == cor_json(b)
            if not same:
                return False
    except Exception:
        return False
    Ins.deserialize = staticmethod(fi)
    Cor.deserialize = staticmethod(fc)
    return True


# ---------------------------------------------------------------------------------------------
# the record of what was received (for `navc plot --messages`)


def jnum(x) -> str:
    """A float as JSON: shortest repr; NaN and ±inf as null (JSON has no NaN; navc plot reads null
    as NaN where a float belongs)."""
    x = float(x)
    return repr(x) if math.isfinite(x) else "null"


def _v3(v) -> str:
    return '{"x":%s,"y":%s,"z":%s}' % (jnum(v.x), jnum(v.y), jnum(v.z))


def _header(h) -> str:
    return '{"stamp":{"sec":%d,"nanosec":%d},"frame_id":%s}' % (
        int(h.stamp.sec), int(h.stamp.nanosec), json.dumps(getattr(h, "frame_id", "")))


def ins_json(m) -> str:
    """nav_correction_msgs/InsSolution as JSON, by hand: 2000 of these a second at 20x."""
    return ('{"header":%s,"latitude":%s,"longitude":%s,"altitude":%s,"velocity":%s,"specific_force":%s,'
            '"roll":%s,"pitch":%s,"yaw":%s,"platform_rate":%s}') % (
        _header(m.header), jnum(m.latitude), jnum(m.longitude), jnum(m.altitude), _v3(m.velocity),
        _v3(m.specific_force), jnum(m.roll), jnum(m.pitch), jnum(m.yaw), _v3(m.platform_rate))


def cor_json(m) -> str:
    """nav_correction_msgs/CorrectedNavigation as JSON, by hand (as ins_json)."""
    return ('{"header":%s,"mode":%s,"latitude":%s,"longitude":%s,"altitude":%s,"velocity":%s,'
            '"roll":%s,"pitch":%s,"yaw":%s,"velocity_covariance":[%s]}') % (
        _header(m.header), json.dumps(m.mode), jnum(m.latitude), jnum(m.longitude), jnum(m.altitude),
        _v3(m.velocity), jnum(m.roll), jnum(m.pitch), jnum(m.yaw),
        ",".join(jnum(c) for c in m.velocity_covariance))


class Recorder:
    """Every message received, one JSON line each: {"topic", "t_rx_ns" (this host's wall clock),
    "msg" (the message's fields as in its .msg)} — the input of `navc plot --messages`."""

    def __init__(self, path: str):
        self.path = path
        self.f = open(path, "w", encoding="utf-8", buffering=1 << 20)
        self.lines = 0

    def _line(self, topic: str, body: str):
        self.f.write('{"topic":"%s","t_rx_ns":%d,"msg":%s}\n' % (topic, time.time_ns(), body))
        self.lines += 1

    def ins(self, m):
        self._line("/ins/solution", ins_json(m))

    def cor(self, m):
        self._line("/nav/corrected", cor_json(m))

    def generic(self, topic: str, m):
        """Any other message, through its field list (20 Hz estimates, 10 Hz truth, 1 Hz diagnostics)."""
        self._line(topic, json.dumps(clean(message_to_ordereddict(m)), separators=(",", ":"), allow_nan=False))

    def close(self):
        self.f.close()


def run_navc_plot(received: str, out_html: str, title: str, node_params: Optional[str]) -> Optional[str]:
    """`navc plot --messages` on the record; None when it worked, else why not."""
    navc = os.path.join(REPO, "target", "release", "navc")
    if not os.access(navc, os.X_OK):
        return f"{show_path(navc)} missing (cargo build --release)"
    cmd = [navc, "plot", "--messages", received, "--out", out_html, "--title", title]
    if node_params:
        cmd += ["--params", node_params]  # the node's own parameter file: its gates
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    except (OSError, subprocess.SubprocessError) as e:
        return f"navc plot: {e}"
    for line in r.stderr.splitlines():
        print(f"  {line}")
    return None if r.returncode == 0 else f"navc plot exited with code {r.returncode}"


CSV_FIELDS = ["t_s", "raw_e", "raw_n", "cor_e", "cor_n", "sigma_e", "sigma_n", "mode", "load_factor"]


def write_csv(path: str, samples: List[dict]):
    """One row per matched truth stamp: errors (m/s), the node's 1σ, mode, load factor."""
    with open(path, "w", encoding="utf-8") as f:
        f.write(",".join(CSV_FIELDS) + "\n")
        for r in samples:
            f.write(f"{r['t']:.3f},{r['raw'][0]:.6e},{r['raw'][1]:.6e},{r['cor'][0]:.6e},{r['cor'][1]:.6e},"
                    f"{r['sig'][0]:.6e},{r['sig'][1]:.6e},{r['mode']},{r['lf']:.4f}\n")


# ---------------------------------------------------------------------------------------------
# launch output: pass through, keep a log, count what matters


class LaunchOutput:
    """A stream for navros.launch: echoes the nodes' log lines, keeps them all in a file, counts
    late drops, refused inputs and warnings. With quiet=True only warnings/errors are echoed."""

    WARN_RE = re.compile(r"\[(WARN|WARNING|ERROR|FATAL)\]")
    LATE_RE = re.compile(r"dropped a message older than the fusion horizon \([^;]*; (\d+) so far\)")

    def __init__(self, log_path: str, quiet: bool):
        self.f = open(log_path, "w", encoding="utf-8")
        self.quiet = quiet
        self.lock = threading.Lock()
        self.warnings: List[str] = []
        self.late_reports: Dict[str, int] = {}
        self.sim_done_line: Optional[str] = None
        self.node_shutdown_line: Optional[str] = None
        self.mode_changes: List[str] = []

    def write(self, s: str):
        with self.lock:
            self.f.write(s)
            for line in s.splitlines():
                self._scan(line)

    def _scan(self, line: str):
        is_warn = bool(self.WARN_RE.search(line))
        m = self.LATE_RE.search(line)
        if m:
            topic = line[:m.start()].rstrip(": ").split()[-1] if line[:m.start()].split() else "?"
            self.late_reports[topic] = max(self.late_reports.get(topic, 0), int(m.group(1)))
        if "platform_sim" in line and ("done at" in line or "interrupted at" in line):
            self.sim_done_line = line
        if "shutting down:" in line:
            self.node_shutdown_line = line
        if "mode →" in line:
            self.mode_changes.append(line)
        if is_warn:
            self.warnings.append(line)
        if not self.quiet or is_warn:
            sys.stdout.write(line + "\n")

    def flush(self):
        with self.lock:
            self.f.flush()
            sys.stdout.flush()

    def close(self):
        with self.lock:
            self.f.close()


# ---------------------------------------------------------------------------------------------
# network evidence


def interfaces() -> List[str]:
    try:
        return [n for _, n in socket.if_nameindex()]
    except OSError:
        return []


def descendants(pid: int) -> List[int]:
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        try:
            with open(f"/proc/{p}/task/{p}/children") as f:
                kids = [int(x) for x in f.read().split()]
        except OSError:
            kids = []
        out += kids
        todo += kids
    return out


def cpu_seconds(pid: int) -> Optional[float]:
    """utime + stime of a live process from /proc, s."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def udp_sockets(pids: List[int]) -> Optional[List[str]]:
    """Local addresses of the UDP sockets of `pids` (from `ss -uanp`), or None without ss."""
    try:
        text = subprocess.run(["ss", "-uanp"], capture_output=True, text=True, timeout=5).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    want = {str(p) for p in pids}
    out = set()
    for line in text.splitlines()[1:]:
        users = re.findall(r"pid=(\d+)", line)
        if users and want.intersection(users):
            parts = line.split()
            if len(parts) >= 4:
                out.add(parts[3].rsplit(":", 1)[0])
    return sorted(out)


def sim_sent(line: Optional[str]) -> Dict[str, int]:
    """The simulator's closing log line -> {'ins': n, 'precession': n, ...}."""
    if not line or "sent " not in line:
        return {}
    part = line.split("sent ", 1)[1].split(";")[0]
    toks = part.split()
    out = {}
    for k, v in zip(toks[::2], toks[1::2]):
        if v.isdigit():
            out[k] = int(v)
    return out


def override_params(path: str, sets: List[str], out_path: str) -> str:
    """Copy of the parameter file with `key=value` (dotted keys, YAML values) set for the node."""
    import yaml
    with open(path, encoding="utf-8") as f:
        data = yaml.safe_load(f) or {}
    params = data.setdefault("nav_correction_node", {}).setdefault("ros__parameters", {})
    for item in sets:
        if "=" not in item:
            raise SystemExit(f"--set {item!r}: expected KEY=VALUE")
        key, value = item.split("=", 1)
        d = params
        parts = key.strip().split(".")
        for part in parts[:-1]:
            d = d.setdefault(part, {})
        d[parts[-1]] = yaml.safe_load(value)
    with open(out_path, "w", encoding="utf-8") as f:
        f.write(f"# {path} with {', '.join(sets)} (written by scripts/demo_monitor.py)\n")
        yaml.safe_dump(data, f, sort_keys=False)
    return out_path


# ---------------------------------------------------------------------------------------------


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="demo_monitor.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--duration", type=float, default=None,
                   help="simulated seconds (default: the scenario's, 3600 s for manoeuvres)")
    p.add_argument("--estimator", default=None,
                   help="kalman | adaptive | jazwinski | bank (default: the parameter file's, kalman)")
    p.add_argument("--qos-depth", type=int, default=1000,
                   help="keep-last depth of both nodes' endpoints (launch arg qos_depth)")
    p.add_argument("--launch", default=os.path.join(REPO, "config/launch/demo.yaml"))
    p.add_argument("--params", default="config/demo.yaml", help="parameter file for both nodes")
    p.add_argument("--out", default=os.path.join(REPO, "demo_out"))
    p.add_argument("--settle", type=float, default=60.0, help="sim seconds left out of the score")
    p.add_argument("--every", type=float, default=10.0, help="table line every this many sim seconds")
    p.add_argument("--rate-factor", type=float, default=20.0,
                   help="only for the wall-clock time-out; the rate itself is in --params")
    p.add_argument("--timeout", type=float, default=None,
                   help="wall seconds before giving up (default: duration/rate + 60)")
    p.add_argument("--quiet-nodes", action="store_true", help="echo only warnings from the nodes")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a nav_correction_node parameter for this run, e.g. "
                        "--set filter.diss.enabled=false (written to OUT/params.yaml)")
    p.add_argument("--launch-arg", action="append", default=[], metavar="NAME:=VALUE",
                   help="extra launch argument for the launch description (e.g. node_qos_depth:=100)")
    p.add_argument("--slow-decode", action="store_true",
                   help="decode /ins/solution and /nav/corrected with cyclonedds's generic deserializer")
    p.add_argument("--plot-only", metavar="RECEIVED",
                   help="only redraw OUT/report.html (navc plot) from an earlier run's received.jsonl")
    a = p.parse_args(argv)
    if a.plot_only:
        os.makedirs(a.out, exist_ok=True)
        why = run_navc_plot(a.plot_only, os.path.join(a.out, "report.html"),
                            f"nav_correction demo — redrawn from {show_path(a.plot_only)}", None)
        if why:
            print(f"demo: {why}")
            return 2
        return 0

    os.chdir(REPO)
    os.makedirs(a.out, exist_ok=True)
    t_wall0 = time.monotonic()
    ifaces = interfaces()
    isolation = ("network namespace (interfaces: " + ", ".join(ifaces) + ")") if ifaces == ["lo"] \
        else f"loopback-pinned, ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')} (host interfaces: {', '.join(ifaces)})"
    print(f"demo: {isolation}", flush=True)

    stop_flag = threading.Event()
    interrupted = []

    def on_signal(signum, _frame):
        if not stop_flag.is_set():
            interrupted.append(signal.Signals(signum).name)
            stop_flag.set()
            print(f"\ndemo: caught {signal.Signals(signum).name}: stopping the nodes "
                  f"(partial summary follows)", flush=True)

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    recorder = Recorder(os.path.join(a.out, "received.jsonl"))
    navros.init()
    node = navros.create_node("demo_monitor")
    M = navros.get_message
    matcher = Matcher()
    counts = {"/nav/corrected": 0, "/ins/solution": 0, "/sim/truth": 0, "/nav/error_estimate": 0,
              "/diagnostics": 0}
    state = {"estimator": "?", "nis": float("nan"), "window": 0, "est_mode": "?", "last_diag": None,
             "final_diag": None,
             "next_report": None, "modes": {}, "gated": 0, "accepted": 0, "nis_list": [],
             "ndim": None, "first_rx": None, "sim_t": 0.0}

    def mark_rx():
        if state["first_rx"] is None:
            state["first_rx"] = time.monotonic()

    header_line = (f"{'sim t s':>8} {'mode':>8} {'estimator':>10} {'|dv| INS':>9} {'|dv| corr':>9} "
                   f"{'3σ corr':>8} {'NIS':>7} {'load n':>6}   (m/s)")

    def report(r):
        if state["next_report"] is None:
            state["next_report"] = math.floor(r["t"] / a.every) * a.every
            print(header_line, flush=True)
        if r["t"] + 1e-6 >= state["next_report"]:
            state["next_report"] = (math.floor(r["t"] / a.every + 1e-9) + 1) * a.every
            raw = math.hypot(*r["raw"])
            cor = math.hypot(*r["cor"])
            s3 = 3 * math.sqrt(r["sig"][0] ** 2 + r["sig"][1] ** 2)
            print(f"{r['t']:8.1f} {r['mode']:>8} {state['estimator']:>10} {raw:9.4f} {cor:9.4f} "
                  f"{s3:8.4f} {state['nis']:7.2f} {r['lf']:6.2f}", flush=True)

    def finish(rec):
        """A truth record with its INS and corrected partners: compute the errors."""
        if rec is None:
            return
        tvE, tvN = rec["tv"]
        ivE, ivN = rec["ins"]
        cvE, cvN, cEE, cNN, mode = rec["cor"]
        rec["raw"] = (ivE - tvE, ivN - tvN)
        rec["cor"] = (cvE - tvE, cvN - tvN)
        rec["sig"] = (math.sqrt(max(cEE, 0.0)), math.sqrt(max(cNN, 0.0)))
        rec["mode"] = mode
        rec.pop("ins")
        rec.pop("tv")
        state["modes"][mode] = state["modes"].get(mode, 0) + 1
        report(rec)

    def on_truth(m):
        mark_rx()
        counts["/sim/truth"] += 1
        recorder.generic("/sim/truth", m)
        k = stamp_ms(m.header)
        t = k / 1000.0
        state["sim_t"] = max(state["sim_t"], t)
        errs = dict(zip(m.error_names, m.errors))
        rec = {"t": t, "tv": (m.velocity.x, m.velocity.y), "lf": m.load_factor,
               "true_dv": (errs.get("dvx", float("nan")), errs.get("dvy", float("nan")))}
        finish(matcher.add_truth(k, rec))

    def on_ins(m):
        mark_rx()
        counts["/ins/solution"] += 1
        recorder.ins(m)
        finish(matcher.add("ins", stamp_ms(m.header), (m.velocity.x, m.velocity.y)))

    def on_cor(m):
        mark_rx()
        counts["/nav/corrected"] += 1
        recorder.cor(m)
        c = m.velocity_covariance
        finish(matcher.add("cor", stamp_ms(m.header), (m.velocity.x, m.velocity.y, c[0], c[3], m.mode)))

    def on_est(m):
        counts["/nav/error_estimate"] += 1
        recorder.generic("/nav/error_estimate", m)
        state["estimator"], state["est_mode"] = m.estimator, m.mode
        state["nis"], state["window"] = m.nis, m.window
        if m.accepted:
            state["accepted"] += 1
        if m.gated:
            state["gated"] += 1
        t = stamp_ms(m.header) / 1000.0
        if t >= a.settle and math.isfinite(m.nis):
            state["nis_list"].append(m.nis)
            state["ndim"] = len(m.innovations)

    def on_diag(m):
        counts["/diagnostics"] += 1
        recorder.generic("/diagnostics", m)
        if any("nav_correction" in s.name for s in m.status):
            state["final_diag"] = m
            # the simulator's linger keeps /clock running after the data stop, so the very last
            # report calls every input stale; the summary shows the last one from while it played
            if stamp_ms(m.header) / 1000.0 <= state["sim_t"] + 1.0:
                state["last_diag"] = m

    if a.slow_decode:
        pass
    elif not install_fast_decoders(M("nav_correction_msgs/msg/InsSolution"),
                                   M("nav_correction_msgs/msg/CorrectedNavigation")):
        print("demo: NOTICE: fast decoders disagree with cyclonedds's; using the generic (slower) one",
              flush=True)
    depth = 4000  # keep-last 2 s of the 2 kHz topics: a slow moment here must not cost samples
    node.create_subscription(M("nav_correction_msgs/msg/SimTruth"), "/sim/truth", on_truth, depth)
    cor_sub = node.create_subscription(M("nav_correction_msgs/msg/CorrectedNavigation"), "/nav/corrected",
                                       on_cor, depth)
    node.create_subscription(M("nav_correction_msgs/msg/ErrorEstimate"), "/nav/error_estimate", on_est, depth)
    node.create_subscription(M("diagnostic_msgs/msg/DiagnosticArray"), "/diagnostics", on_diag, depth)

    out = LaunchOutput(os.path.join(a.out, "launch.log"), a.quiet_nodes)
    if a.estimator:
        a.set.insert(0, f"filter.estimator={a.estimator}")
    if a.set:
        a.params = override_params(a.params, a.set, os.path.join(a.out, "params.yaml"))
        print(f"demo: node parameters: {', '.join(a.set)} (on top of the parameter file, "
              f"written to {show_path(a.params)})", flush=True)
    largs = {"params": a.params, "qos_depth": str(a.qos_depth),
             "duration_s": "null" if a.duration is None else repr(float(a.duration))}
    for item in a.launch_arg:
        if ":=" not in item:
            raise SystemExit(f"--launch-arg {item!r}: expected NAME:=VALUE")
        k, v = item.split(":=", 1)
        largs[k] = v
    handle = navlaunch.launch(a.launch, largs, out=out)
    sim_pid = {pr.name: pr.pid for pr in handle.procs}
    t_launch = time.monotonic()

    failure = None
    cpu: Dict[str, float] = {}
    next_cpu = 0.0
    ins_sub = None
    sockets = None
    duration_guess = a.duration if a.duration is not None else 3600.0
    timeout = a.timeout if a.timeout is not None else duration_guess / a.rate_factor + 60.0
    while True:
        navros.spin_once(node, 0.05)
        if ins_sub is None and cor_sub.get_publisher_count() > 0:
            ins_sub = node.create_subscription(M("nav_correction_msgs/msg/InsSolution"), "/ins/solution",
                                               on_ins, depth)
            print(f"demo: node discovered after {time.monotonic() - t_launch:.2f} s; "
                  f"subscribed to /ins/solution", flush=True)
        if stop_flag.is_set():
            break
        rc = handle.returncodes
        if rc.get("platform_sim") is not None:
            if rc["platform_sim"] != 0:
                failure = f"platform_sim exited with code {rc['platform_sim']}"
            break
        if rc.get("nav_correction_node") is not None:
            failure = f"nav_correction_node exited early with code {rc['nav_correction_node']}"
            break
        if time.monotonic() >= next_cpu:
            next_cpu = time.monotonic() + 0.5
            for name, pid in sim_pid.items():
                c = cpu_seconds(pid)
                if c is not None:
                    cpu[name] = c
        if sockets is None and state["sim_t"] > 5.0:
            sockets = udp_sockets([os.getpid()] + descendants(os.getpid()))
        if time.monotonic() - t_launch > timeout:
            failure = f"time-out: no end of the scenario after {timeout:.0f} s wall"
            break
        if ins_sub is None and time.monotonic() - t_launch > 30:
            failure = "the node's /nav/corrected publisher was not discovered within 30 s"
            break
    t_end_play = time.monotonic()
    # drain what is in flight, then stop the node (SIGINT; the launcher escalates if needed)
    navros.spin_until(node, lambda: False, 0.3)
    launch_rc = handle.stop()
    navros.spin_until(node, lambda: False, 0.2)
    node_rc = handle.returncodes.get("nav_correction_node")
    import resource
    ru = resource.getrusage(resource.RUSAGE_SELF)
    cpu["demo_monitor"] = ru.ru_utime + ru.ru_stime
    wall_total = time.monotonic() - t_wall0
    play_wall = t_end_play - (state["first_rx"] or t_end_play)
    navros.shutdown()
    recorder.close()
    out.close()
    signal.signal(signal.SIGINT, signal.SIG_DFL)

    # ---- summary ---------------------------------------------------------------------------
    samples = matcher.matched
    samples.sort(key=lambda s: s["t"])
    post = [s for s in samples if s["t"] >= a.settle]
    raw_h = [math.hypot(*s["raw"]) for s in post]
    cor_h = [math.hypot(*s["cor"]) for s in post]
    raw_rms, cor_rms = rms(raw_h), rms(cor_h)
    inside_e = sum(abs(s["cor"][0]) <= 3 * s["sig"][0] for s in post)
    inside_n = sum(abs(s["cor"][1]) <= 3 * s["sig"][1] for s in post)
    inside_both = sum(abs(s["cor"][0]) <= 3 * s["sig"][0] and abs(s["cor"][1]) <= 3 * s["sig"][1]
                      for s in post)
    # cross-check: INS minus truth from the stamps vs the simulator's own true error (dvx, dvy)
    xcheck = max((max(abs(s["raw"][0] - s["true_dv"][0]), abs(s["raw"][1] - s["true_dv"][1]))
                  for s in samples if math.isfinite(s["true_dv"][0])), default=float("nan"))
    nis = state["nis_list"]
    summary = {
        "scenario": "manoeuvres", "estimator": state["estimator"], "isolation": isolation,
        "duration_sim_s": samples[-1]["t"] if samples else 0.0,
        "settle_s": a.settle, "interrupted": bool(interrupted),
        "wall_s": {"total": round(wall_total, 2), "receiving": round(play_wall, 2)},
        "samples_scored": len(post), "samples_matched": len(samples),
        "truth_unmatched": matcher.unmatched_truth + len(matcher.truth),
        "truth_unmatched_examples": (matcher.unmatched_examples +
                                     [(k, sorted(x for x in ("ins", "cor") if x in r))
                                      for k, r in list(matcher.truth.items())[:10]])[:10],
        "raw_ins": {"rms_mps": raw_rms, "max_mps": max(raw_h, default=float("nan"))},
        "corrected": {"rms_mps": cor_rms, "max_mps": max(cor_h, default=float("nan"))},
        "ratio_corrected_over_raw": cor_rms / raw_rms if raw_h and raw_rms > 0 else float("nan"),
        "inside_3sigma": {"east": inside_e / len(post) if post else float("nan"),
                          "north": inside_n / len(post) if post else float("nan"),
                          "both": inside_both / len(post) if post else float("nan")},
        "nis": {"mean": sum(nis) / len(nis) if nis else float("nan"), "count": len(nis),
                "innovation_dim": state["ndim"]},
        "updates": {"accepted": state["accepted"], "gated": state["gated"]},
        "modes_at_truth_stamps": state["modes"],
        "messages_received": counts,
        "ins_minus_truth_vs_sim_true_error_max_mps": xcheck,
        "node_late_drops_logged": out.late_reports,
        "node_warnings": out.warnings[-20:],
        "sim_log": out.sim_done_line, "node_shutdown_log": out.node_shutdown_line,
        "udp_local_addresses": sockets,
        "cpu_s": {k: round(v, 2) for k, v in cpu.items()},
        "launch_exit_code": launch_rc, "node_exit_code": node_rc,
        "failure": failure,
    }
    def diag_json(dm):
        return None if dm is None else [
            {"name": s.name, "level": int(s.level), "message": s.message,
             "values": {kv.key: kv.value for kv in s.values}} for s in dm.status]

    d = state["last_diag"] or state["final_diag"]
    summary["last_diagnostics_while_playing"] = diag_json(state["last_diag"])
    summary["final_diagnostics"] = diag_json(state["final_diag"])

    print("\n==== demo summary " + "=" * 60)
    print(f"isolation       : {isolation}")
    if sockets is not None:
        print(f"UDP bound by us : {', '.join(sockets) or '(none seen)'}")
    print(f"sim time        : {summary['duration_sim_s']:.1f} s of manoeuvres, estimator "
          f"{state['estimator']}; wall {wall_total:.1f} s total ({play_wall:.1f} s receiving data)"
          + ("  [INTERRUPTED: partial]" if interrupted else ""))
    print("messages        : " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    sent = sim_sent(out.sim_done_line)
    if sent:
        summary["sim_sent"] = sent
        lost = {"/ins/solution": sent.get("ins", 0) - counts["/ins/solution"],
                "/sim/truth": sent.get("truth", 0) - counts["/sim/truth"]}
        summary["monitor_missed"] = lost
        print("simulator sent  : " + ", ".join(f"{k} {v}" for k, v in sent.items())
              + f"; this monitor missed /ins/solution {lost['/ins/solution']}, /sim/truth {lost['/sim/truth']}")
    if cpu:
        print("CPU time        : " + ", ".join(f"{k} {v:.1f} s" for k, v in cpu.items())
              + f" (over {play_wall:.1f} s of data; node and simulator sampled every 0.5 s)")
    print(f"matched         : {len(samples)} truth stamps with INS + corrected "
          f"({summary['truth_unmatched']} truth stamps unmatched); scored after {a.settle:g} s: {len(post)}")
    if post:
        print(f"horizontal |dv| : raw INS RMS {raw_rms:.4f} m/s (max {max(raw_h):.4f}); corrected RMS "
              f"{cor_rms:.4f} m/s (max {max(cor_h):.4f}); ratio {summary['ratio_corrected_over_raw']:.4f} "
              f"(raw/corrected = {raw_rms / cor_rms if cor_rms > 0 else float('inf'):.1f}x)")
        print(f"inside ±3σ      : east {100 * inside_e / len(post):.1f} %, north "
              f"{100 * inside_n / len(post):.1f} %, both {100 * inside_both / len(post):.1f} %")
    if nis:
        print(f"NIS             : mean {summary['nis']['mean']:.2f} over {len(nis)} updates "
              f"(innovation dim {state['ndim']}); gated {state['gated']}")
    print("modes           : " + ", ".join(f"{k} {v}" for k, v in state["modes"].items()))
    if math.isfinite(xcheck):
        print(f"stamp check     : |(INS − truth) − sim true error| ≤ {xcheck:.2e} m/s")
    if out.late_reports:
        print("late drops      : node logged " +
              ", ".join(f"{k} ≥ {v}" for k, v in out.late_reports.items()))
    if d is not None:
        print("last /diagnostics (while the simulator played):" if state["last_diag"] is not None
              else "last /diagnostics:")
        for s in d.status:
            lvl = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}.get(int(s.level), str(s.level))
            vals = " ".join(f"{kv.key}={kv.value}" for kv in s.values)
            print(f"  [{lvl:5}] {s.name}: {s.message} | {vals}")
    if out.node_shutdown_line:
        print(f"node            : {out.node_shutdown_line.split('] ', 1)[-1]}")
    if out.sim_done_line:
        print(f"simulator       : {out.sim_done_line.split('] ', 1)[-1]}")

    report_html = os.path.join(a.out, "report.html")
    names = ["summary.json"]
    if samples:
        write_csv(os.path.join(a.out, "samples.csv"), samples)
        names.append("samples.csv")
    summary["received_lines"] = recorder.lines
    if counts["/nav/corrected"]:
        print(f"report          : navc plot --messages {show_path(recorder.path)} ({recorder.lines} messages)")
        why = run_navc_plot(recorder.path, report_html,
                            f"nav_correction demo — manoeuvres, {state['estimator']}, {summary['duration_sim_s']:.0f} s sim "
                            f"(what the monitor received from the node over DDS)",
                            a.params)
        if why:
            print(f"demo: NOTICE: no report: {why}")
            summary["report_failure"] = why
        else:
            summary["plot"] = show_path(report_html)
            names.append("report.html")
    names.append("received.jsonl")
    with open(os.path.join(a.out, "summary.json"), "w", encoding="utf-8") as f:
        json.dump(clean(summary), f, indent=2, allow_nan=False)
        f.write("\n")
    names.append("launch.log")
    print("wrote           : " + ", ".join(show_path(os.path.join(a.out, n)) for n in names))

    if interrupted:
        print("demo: interrupted — the numbers above are partial")
        return 130
    if failure:
        print(f"demo: FAILED — {failure}")
        return 2
    if not post:
        print("demo: FAILED — no matched samples after the settle time (discovery? did the simulator play?)")
        return 2
    if cor_rms < raw_rms:
        print(f"demo: OK — corrected RMS {cor_rms:.4f} m/s < raw INS RMS {raw_rms:.4f} m/s")
        return 0
    print(f"demo: FAILED — corrected RMS {cor_rms:.4f} m/s is not below raw INS RMS {raw_rms:.4f} m/s")
    return 1


if __name__ == "__main__":
    sys.exit(main())
