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
  5. when the simulator exits (scenario end) the launcher SIGINTs the node; we drain, print the
     summary, write demo_out/velocity_error.svg and demo_out/summary.json.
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
    then float64s. tail 'ins': latitude..velocity; 'cor': ...velocity, roll, pitch, yaw, cov[4].
    """
    import struct

    def decode(data, has_header=True, use_version_2=None):
        buf = memoryview(data)
        base = 4 if has_header else 0
        e = "<" if (not has_header or buf[1] & 1) else ">"
        sec, nsec, n = struct.unpack_from(e + "iII", buf, base)
        pos = 12 + n
        mode = None
        if tail == "cor":
            pos = (pos + 3) & ~3
            (m,) = struct.unpack_from(e + "I", buf, base + pos)
            mode = bytes(buf[base + pos + 4: base + pos + 4 + m - 1]).decode("utf-8")
            pos += 4 + m
        pos = (pos + 7) & ~7
        obj = object.__new__(cls)
        obj.header = _NS(stamp=_NS(sec=sec, nanosec=nsec))
        if tail == "ins":
            vals = struct.unpack_from(e + "6d", buf, base + pos)
            obj.velocity = _NS(x=vals[3], y=vals[4], z=vals[5])
        else:
            vals = struct.unpack_from(e + "13d", buf, base + pos)
            obj.velocity = _NS(x=vals[3], y=vals[4], z=vals[5])
            obj.mode = mode
            obj.velocity_covariance = list(vals[9:13])
        return obj

    return decode


def install_fast_decoders(Ins, Cor) -> bool:
    """Install the fast decoders after checking them against the generic one; False if they differ."""
    V3 = navros.get_message("geometry_msgs/msg/Vector3")
    ins = Ins(latitude=0.97, longitude=0.65, altitude=6000.0,
              velocity=V3(x=1.25, y=-220.5, z=0.125))
    ins.header.stamp.sec, ins.header.stamp.nanosec, ins.header.frame_id = 123, 450000000, "map"
    cor = Cor(mode="gnss_diss", velocity=V3(x=-3.5, y=219.75, z=-0.5),
              velocity_covariance=[1e-4, 2e-6, 2e-6, 3e-4])
    cor.header.stamp.sec, cor.header.stamp.nanosec, cor.header.frame_id = 7, 10000000, "mapx"
    fi, fc = _fast_decoder(Ins, "ins"), _fast_decoder(Cor, "cor")
    try:
        for msg, f in ((ins, fi), (cor, fc)):
            data = msg.serialize(use_version_2=False)
            a, b = type(msg).deserialize(data), f(data)
            same = (a.header.stamp.sec == b.header.stamp.sec and a.header.stamp.nanosec == b.header.stamp.nanosec
                    and a.velocity.x == b.velocity.x and a.velocity.y == b.velocity.y)
            if isinstance(msg, Cor):
                same = same and a.mode == b.mode and list(a.velocity_covariance) == b.velocity_covariance
            if not same:
                return False
    except Exception:
        return False
    Ins.deserialize = staticmethod(fi)
    Cor.deserialize = staticmethod(fc)
    return True


# ---------------------------------------------------------------------------------------------
# SVG (hand-written: no plotting dependency)


def nice_ticks(lo: float, hi: float, n: int = 6):
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        hi = lo + 1.0
    raw = (hi - lo) / max(1, n)
    mag = 10 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw)
    first = math.ceil(lo / step - 1e-9) * step
    ticks = []
    t = first
    while t <= hi + step * 1e-9:
        ticks.append(0.0 if abs(t) < step * 1e-9 else t)
        t += step
    return ticks, step


def fmt_tick(v: float, step: float) -> str:
    if step >= 1:
        return f"{v:.0f}"
    digits = max(0, -int(math.floor(math.log10(step))))
    if abs(step * 10 ** digits - round(step * 10 ** digits)) > 1e-6:
        digits += 1
    return f"{v:.{digits}f}"


def decimate(ts, ys, buckets: int):
    """Min/max per time bucket: keeps the envelope of a noisy series with few points."""
    n = len(ts)
    if n <= 2 * buckets:
        return list(zip(ts, ys))
    out = []
    t0, t1 = ts[0], ts[-1]
    width = (t1 - t0) / buckets or 1.0
    i = 0
    for b in range(buckets):
        hi_t = t0 + (b + 1) * width
        j = i
        while j < n and (ts[j] <= hi_t or b == buckets - 1):
            j += 1
        if j > i:
            seg = range(i, j)
            imin = min(seg, key=lambda q: ys[q])
            imax = max(seg, key=lambda q: ys[q])
            for q in sorted({imin, imax}):
                out.append((ts[q], ys[q]))
        i = j
    return out


def esc(s: str) -> str:
    return s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def write_svg(path: str, samples: List[dict], settle_s: float, title: str, subtitle: str):
    """Two panels (east, north); each a full-scale plot of raw vs corrected error and a zoom strip
    on the corrected error with its ±3σ band."""
    W, left, right = 1000, 80, 20
    pw = W - left - right
    top = 98
    main_h, zoom_h, gap_in, gap_panel = 210, 130, 46, 64
    H = top + 2 * (main_h + gap_in + zoom_h) + gap_panel + 50
    ts = [s["t"] for s in samples]
    t_lo = min(ts) if ts else 0.0
    t_hi = max(ts) if ts else 1.0
    if t_hi <= t_lo:
        t_hi = t_lo + 1.0
    xt, xstep = nice_ticks(0.0 if t_lo < 0.1 * (t_hi - t_lo) else t_lo, t_hi, 10)
    x_lo, x_hi = min(t_lo, xt[0]), max(t_hi, xt[-1])

    def X(t):
        return left + (t - x_lo) / (x_hi - x_lo) * pw

    C_RAW, C_COR, C_BAND = "#d95f02", "#1f4e9c", "#9ecae1"
    o = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" '
         f'viewBox="0 0 {W} {H}" font-family="DejaVu Sans, Arial, sans-serif" font-size="12">',
         f'<rect x="0" y="0" width="{W}" height="{H}" fill="white"/>',
         f'<text x="{W / 2}" y="24" text-anchor="middle" font-size="16" font-weight="bold">{esc(title)}</text>',
         f'<text x="{W / 2}" y="42" text-anchor="middle" font-size="12" fill="#444">{esc(subtitle)}</text>']
    # legend
    lx, ly = left + 10, 60
    o.append(f'<line x1="{lx}" y1="{ly}" x2="{lx + 28}" y2="{ly}" stroke="{C_RAW}" stroke-width="2"/>'
             f'<text x="{lx + 34}" y="{ly + 4}">raw INS error (INS − truth)</text>')
    lx += 230
    o.append(f'<line x1="{lx}" y1="{ly}" x2="{lx + 28}" y2="{ly}" stroke="{C_COR}" stroke-width="1.5"/>'
             f'<text x="{lx + 34}" y="{ly + 4}">corrected error (corrected − truth)</text>')
    lx += 270
    o.append(f'<rect x="{lx}" y="{ly - 6}" width="28" height="12" fill="{C_BAND}" fill-opacity="0.7"/>'
             f'<text x="{lx + 34}" y="{ly + 4}">±3σ from velocity_covariance</text>')
    lx += 220
    o.append(f'<line x1="{lx}" y1="{ly}" x2="{lx + 28}" y2="{ly}" stroke="#888" stroke-dasharray="4,3"/>'
             f'<text x="{lx + 34}" y="{ly + 4}">end of settle ({settle_s:g} s)</text>')

    def axes(y0, h, ylo, yhi, label, show_xlabels):
        yt, ystep = nice_ticks(ylo, yhi, 5)
        ylo, yhi = min(ylo, yt[0]), max(yhi, yt[-1])

        def Y(v):
            v = min(max(v, ylo), yhi)
            return y0 + h - (v - ylo) / (yhi - ylo) * h

        g = [f'<rect x="{left}" y="{y0}" width="{pw}" height="{h}" fill="none" stroke="#222"/>']
        for v in yt:
            y = Y(v)
            g.append(f'<line x1="{left}" y1="{y:.1f}" x2="{left + pw}" y2="{y:.1f}" stroke="#e4e4e4"/>'
                     f'<line x1="{left - 5}" y1="{y:.1f}" x2="{left}" y2="{y:.1f}" stroke="#222"/>'
                     f'<text x="{left - 8}" y="{y + 4:.1f}" text-anchor="end">{fmt_tick(v, ystep)}</text>')
        for v in xt:
            x = X(v)
            g.append(f'<line x1="{x:.1f}" y1="{y0}" x2="{x:.1f}" y2="{y0 + h}" stroke="#f0f0f0"/>'
                     f'<line x1="{x:.1f}" y1="{y0 + h}" x2="{x:.1f}" y2="{y0 + h + 5}" stroke="#222"/>')
            if show_xlabels:
                g.append(f'<text x="{x:.1f}" y="{y0 + h + 18}" text-anchor="middle">{fmt_tick(v, xstep)}</text>')
        if ylo < 0 < yhi:
            g.append(f'<line x1="{left}" y1="{Y(0):.1f}" x2="{left + pw}" y2="{Y(0):.1f}" stroke="#999"/>')
        if x_lo < settle_s < x_hi:
            g.append(f'<line x1="{X(settle_s):.1f}" y1="{y0}" x2="{X(settle_s):.1f}" y2="{y0 + h}" '
                     f'stroke="#888" stroke-dasharray="4,3"/>')
        g.append(f'<text transform="translate({left - 58},{y0 + h / 2}) rotate(-90)" '
                 f'text-anchor="middle">{esc(label)}</text>')
        return g, Y

    gap_s = max(2.0, 3.0 * (t_hi - t_lo) / 700)  # a hole in the data longer than this is drawn as one

    def runs(pts):
        run = []
        for p in pts:
            if run and p[0] - run[-1][0] > gap_s:
                yield run
                run = []
            run.append(p)
        if run:
            yield run

    def polyline(pts, Y, color, width):
        out = []
        for run in runs(pts):
            d = " ".join(f"{X(t):.1f},{Y(v):.1f}" for t, v in run)
            out.append(f'<polyline points="{d}" fill="none" stroke="{color}" stroke-width="{width}" '
                       f'stroke-linejoin="round"/>')
        return "\n".join(out)

    def band(Y, t_band, s_band):
        out = []
        for run in runs(list(zip(t_band, s_band))):
            up = [f"{X(t):.1f},{Y(3 * s):.1f}" for t, s in run]
            dn = [f"{X(t):.1f},{Y(-3 * s):.1f}" for t, s in reversed(run)]
            out.append(f'<polygon points="{" ".join(up + dn)}" fill="{C_BAND}" fill-opacity="0.7" stroke="none"/>')
        return "\n".join(out)

    buckets = 700
    y = top
    for axis, name in ((0, "east"), (1, "north")):
        raw = [s["raw"][axis] for s in samples]
        cor = [s["cor"][axis] for s in samples]
        sig = [s["sig"][axis] for s in samples]
        # band: keep the max sigma per bucket (an envelope, as for the error series)
        band_pts = decimate(ts, sig, buckets // 2) if samples else []
        tb = [p[0] for p in band_pts]
        sb = [p[1] for p in band_pts]
        raw_pts = decimate(ts, raw, buckets)
        cor_pts = decimate(ts, cor, buckets)
        # full scale: fits the raw and corrected errors; the band (huge at the prior) is clipped
        allv = raw + cor
        m = max((abs(v) for v in allv if math.isfinite(v)), default=1.0) or 1.0
        o.append(f'<text x="{left}" y="{y - 8}" font-weight="bold" font-size="13">'
                 f'{name.capitalize()} velocity error</text>')
        g, Y = axes(y, main_h, -m * 1.05, m * 1.05, f"{name}, m/s", False)
        o += g
        clip = f"clipm{axis}"
        o.append(f'<clipPath id="{clip}"><rect x="{left}" y="{y}" width="{pw}" height="{main_h}"/></clipPath>')
        o.append(f'<g clip-path="url(#{clip})">')
        o.append(band(Y, tb, sb))
        o.append(polyline(raw_pts, Y, C_RAW, 2))
        o.append(polyline(cor_pts, Y, C_COR, 1.2))
        o.append("</g>")
        y += main_h + gap_in
        # zoom: after the settle, scaled to the corrected error and its band
        post = [i for i, t in enumerate(ts) if t >= settle_s] or list(range(len(ts)))
        zv = [abs(cor[i]) for i in post] + [3 * sig[i] for i in post]
        zm = max((v for v in zv if math.isfinite(v)), default=1.0) or 1.0
        o.append(f'<text x="{left}" y="{y - 8}" fill="#333">{name}, zoomed: corrected error and its '
                 f'±3σ band (y fitted after the settle; the raw INS error is off this scale)</text>')
        g, Y = axes(y, zoom_h, -zm * 1.1, zm * 1.1, "zoom, m/s", True)
        o += g
        clip = f"clipz{axis}"
        o.append(f'<clipPath id="{clip}"><rect x="{left}" y="{y}" width="{pw}" height="{zoom_h}"/></clipPath>')
        o.append(f'<g clip-path="url(#{clip})">')
        o.append(band(Y, tb, sb))
        o.append(polyline(cor_pts, Y, C_COR, 1.0))
        o.append("</g>")
        y += zoom_h + gap_panel
    o.append(f'<text x="{left + pw / 2}" y="{H - 14}" text-anchor="middle">sim time, s</text>')
    o.append("</svg>")
    with open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(x for x in o if x) + "\n")


CSV_FIELDS = ["t_s", "raw_e", "raw_n", "cor_e", "cor_n", "sigma_e", "sigma_n", "mode", "load_factor"]


def write_csv(path: str, samples: List[dict]):
    """One row per matched truth stamp: errors (m/s), the node's 1σ, mode, load factor."""
    with open(path, "w", encoding="utf-8") as f:
        f.write(",".join(CSV_FIELDS) + "\n")
        for r in samples:
            f.write(f"{r['t']:.3f},{r['raw'][0]:.6e},{r['raw'][1]:.6e},{r['cor'][0]:.6e},{r['cor'][1]:.6e},"
                    f"{r['sig'][0]:.6e},{r['sig'][1]:.6e},{r['mode']},{r['lf']:.4f}\n")


def read_csv(path: str) -> List[dict]:
    out = []
    with open(path, encoding="utf-8") as f:
        next(f)
        for line in f:
            v = line.rstrip("\n").split(",")
            out.append({"t": float(v[0]), "raw": (float(v[1]), float(v[2])), "cor": (float(v[3]), float(v[4])),
                        "sig": (float(v[5]), float(v[6])), "mode": v[7], "lf": float(v[8])})
    return out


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
    p.add_argument("--plot-only", metavar="CSV",
                   help="only redraw OUT/velocity_error.svg from a samples.csv of an earlier run")
    a = p.parse_args(argv)
    if a.plot_only:
        os.makedirs(a.out, exist_ok=True)
        samples = read_csv(a.plot_only)
        write_svg(os.path.join(a.out, "velocity_error.svg"), samples, a.settle,
                  "nav_correction demo — manoeuvres (redrawn)", f"from {a.plot_only}")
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
        finish(matcher.add("ins", stamp_ms(m.header), (m.velocity.x, m.velocity.y)))

    def on_cor(m):
        mark_rx()
        counts["/nav/corrected"] += 1
        c = m.velocity_covariance
        finish(matcher.add("cor", stamp_ms(m.header), (m.velocity.x, m.velocity.y, c[0], c[3], m.mode)))

    def on_est(m):
        counts["/nav/error_estimate"] += 1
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

    svg = os.path.join(a.out, "velocity_error.svg")
    if samples:
        write_csv(os.path.join(a.out, "samples.csv"), samples)
        write_svg(svg, samples, a.settle,
                  f"nav_correction demo — manoeuvres, {state['estimator']}, {summary['duration_sim_s']:.0f} s sim",
                  f"horizontal velocity error vs /sim/truth: raw INS RMS {raw_rms:.3f} m/s, corrected "
                  f"RMS {cor_rms:.3f} m/s after {a.settle:g} s; {100 * inside_both / max(1, len(post)):.0f} % "
                  f"inside ±3σ")
        summary["plot"] = show_path(svg)
    with open(os.path.join(a.out, "summary.json"), "w", encoding="utf-8") as f:
        json.dump(clean(summary), f, indent=2, allow_nan=False)
        f.write("\n")
    names = ["summary.json"] + (["velocity_error.svg", "samples.csv"] if samples else []) + ["launch.log"]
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
