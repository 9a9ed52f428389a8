#!/usr/bin/env python3
"""FilterPy / numpy peer of `navc bench`: numeric cross-check and timing on identical inputs.

Reads the dump written by `navc bench --dump FILE` (F, G, Q, H, R, P0, x0, the z sequence and our
Kalman filter's x and P after each of the first K steps), then

1. runs `filterpy.kalman.KalmanFilter` (dim_x=8, dim_z=2; F, Q = G Q Gᵀ, H, R, P, x as dumped)
   predict() + update(z) over the first K measurements and checks that its x and P match ours to a
   relative 1e-9 (FilterPy's update is also the Joseph form), and the same for a bare-numpy step;
2. times FilterPy predict() + update() and the bare-numpy step with the same method as navc
   (warm-up batches, then B batches over the whole z sequence, each from a fresh filter made
   outside the timed region; median ns/step over batches, min/max batch; wall clock and the
   thread's CPU time);
3. writes one JSON object (--out) and, given navc's own `--json` output (--navc-json), prints the
   combined table with the ratios peer ns / ours ns.

The comparison is relative to each quantity's own scale: |Δx_i| ≤ rtol·max(|x_i|, √P_ii) and
|ΔP_ij| ≤ rtol·√(P_ii·P_jj) (a covariance's off-diagonal elements are only meaningful relative to
the variances; an element-wise test on near-zero correlations would test rounding, not the filter).
The element-wise maximum relative difference is reported too.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from importlib import metadata
from pathlib import Path

import numpy as np

RTOL = 1e-9


def load_dump(path):
    with open(path) as f:
        d = json.load(f)
    if d.get("format") != "navc-bench-dump/1":
        raise ValueError(f"{path}: not a navc bench dump (format {d.get('format')!r})")
    a = {k: np.array(d[k], dtype=float) for k in ("F", "G", "Q", "Qd", "H", "R", "P0", "x0", "z")}
    a["k_steps"] = int(d["k_steps"])
    a["ours_x"] = np.array(d["ours"]["x"], dtype=float)
    a["ours_P"] = np.array(d["ours"]["P"], dtype=float)
    a["dt_s"] = d["dt_s"]
    a["scenario"] = d.get("scenario", {})
    return a


def process_noise(d):
    """Q = G Q Gᵀ, formed here from the dumped G and Q (not taken from our Qd)."""
    return d["G"] @ d["Q"] @ d["G"].T


def make_filterpy(d):
    from filterpy.kalman import KalmanFilter

    n, m = d["F"].shape[0], d["H"].shape[0]
    kf = KalmanFilter(dim_x=n, dim_z=m)
    kf.F = d["F"].copy()
    kf.Q = process_noise(d)
    kf.H = d["H"].copy()
    kf.R = d["R"].copy()
    kf.P = d["P0"].copy()
    kf.x = d["x0"].reshape(n, 1).copy()
    return kf


def run_filterpy(d, steps):
    kf = make_filterpy(d)
    xs, ps = [], []
    for k in range(steps):
        kf.predict()
        kf.update(d["z"][k])
        xs.append(kf.x.ravel().copy())
        ps.append(kf.P.copy())
    return np.array(xs), np.array(ps)


class NumpyKF:
    """The same step in bare numpy: x = Fx, P = FPFᵀ + Qd; Joseph update."""

    def __init__(self, d):
        self.F, self.FT = d["F"].copy(), d["F"].T.copy()
        self.Qd = process_noise(d)
        self.H, self.HT = d["H"].copy(), d["H"].T.copy()
        self.R = d["R"].copy()
        self.I = np.eye(self.F.shape[0])
        self.x = d["x0"].copy()
        self.P = d["P0"].copy()

    def step(self, z):
        x = self.F @ self.x
        P = self.F @ self.P @ self.FT + self.Qd
        y = z - self.H @ x
        PHT = P @ self.HT
        S = self.H @ PHT + self.R
        K = PHT @ np.linalg.inv(S)
        self.x = x + K @ y
        IKH = self.I - K @ self.H
        self.P = IKH @ P @ IKH.T + K @ self.R @ K.T


def run_numpy(d, steps):
    kf = NumpyKF(d)
    xs, ps = [], []
    for k in range(steps):
        kf.step(d["z"][k])
        xs.append(kf.x.copy())
        ps.append(kf.P.copy())
    return np.array(xs), np.array(ps)


def compare(ours_x, ours_p, peer_x, peer_p, rtol=RTOL):
    """Scale-aware relative differences (see the module doc); returns a dict with `ok`."""
    k = min(len(ours_x), len(peer_x))
    ox, op, px, pp = ours_x[:k], ours_p[:k], peer_x[:k], peer_p[:k]
    sd = np.sqrt(np.clip(np.einsum("kii->ki", op), 0.0, None))  # √P_ii per step
    x_scale = np.maximum(np.abs(ox), sd)
    p_scale = sd[:, :, None] * sd[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        rel_x = np.where(x_scale > 0, np.abs(px - ox) / x_scale, np.abs(px - ox))
        rel_p = np.where(p_scale > 0, np.abs(pp - op) / p_scale, np.abs(pp - op))
        ew_x = np.where(ox != 0, np.abs(px - ox) / np.abs(ox), np.abs(px - ox))
        ew_p = np.where(op != 0, np.abs(pp - op) / np.abs(op), np.abs(pp - op))
    finite = bool(np.all(np.isfinite(px)) and np.all(np.isfinite(pp)))
    out = {
        "k_steps": int(k),
        "rtol": rtol,
        "max_rel_x": float(np.max(rel_x)) if k else 0.0,
        "max_rel_P": float(np.max(rel_p)) if k else 0.0,
        "max_elementwise_rel_x": float(np.max(ew_x)) if k else 0.0,
        "max_elementwise_rel_P": float(np.max(ew_p)) if k else 0.0,
        "final_P_diag_ours": np.diag(op[-1]).tolist() if k else [],
    }
    out["ok"] = bool(k > 0 and finite and out["max_rel_x"] <= rtol and out["max_rel_P"] <= rtol)
    return out


def crosscheck(d, rtol=RTOL):
    """FilterPy and numpy against our dumped x, P (first k_steps steps)."""
    k = d["k_steps"]
    fx, fp = run_filterpy(d, k)
    nx, np_ = run_numpy(d, k)
    return {
        "filterpy_vs_ours": compare(d["ours_x"], d["ours_P"], fx, fp, rtol),
        "numpy_vs_ours": compare(d["ours_x"], d["ours_P"], nx, np_, rtol),
        "qd_ours_vs_numpy_max_abs": float(np.max(np.abs(d["Qd"] - process_noise(d)))),
    }


def _median(v):
    v = sorted(v)
    n = len(v)
    return v[n // 2] if n % 2 else 0.5 * (v[n // 2 - 1] + v[n // 2])


def time_batches(make, step, zs, warmup, batches):
    """ns/step per timed batch: each batch runs the whole z sequence from a fresh filter made
    outside the timed region. Wall clock (perf_counter_ns) and the thread's CPU time
    (thread_time_ns: the clock navc reads for its cpu_* numbers)."""
    wall, cpu = [], []
    for b in range(warmup + batches):
        f = make()
        c0 = time.thread_time_ns()
        t0 = time.perf_counter_ns()
        for z in zs:
            step(f, z)
        ns = time.perf_counter_ns() - t0
        cns = time.thread_time_ns() - c0
        if b >= warmup:
            wall.append(ns / len(zs))
            cpu.append(cns / len(zs))
    return {
        "median_ns": _median(wall),
        "min_ns": min(wall),
        "max_ns": max(wall),
        "cpu_median_ns": _median(cpu),
        "cpu_min_ns": min(cpu),
        "batches": len(wall),
        "steps_per_batch": len(zs),
    }


def _fp_step(kf, z):
    kf.predict()
    kf.update(z)


def bench(d, warmup, batches, steps=None):
    zs = list(d["z"] if steps is None else d["z"][:steps])
    return {
        "filterpy": time_batches(lambda: make_filterpy(d), _fp_step, zs, warmup, batches),
        "numpy": time_batches(lambda: NumpyKF(d), NumpyKF.step, zs, warmup, batches),
    }


def _loadavg():
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return None


def versions():
    out = {"python": sys.version.split()[0]}
    for pkg in ("filterpy", "numpy"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def combined_table(navc, peer):
    """navc's rows with the ratios peer/ours: FilterPy of the wall-clock medians, of the fastest
    batches (on a shared machine the least disturbed) and of the CPU-time medians; numpy of the
    CPU-time medians."""
    f = peer["timing"]["filterpy"]
    n = peer["timing"]["numpy"]

    def ratio(a, b):
        return f"{a / b:.1f}" if a and b else "-"

    lines = []
    la = navc.get("loadavg"), peer.get("loadavg")
    if any(la):
        lines.append(f"load average (1/5/15 min) at start: navc {la[0]}, python {la[1]} on {navc.get('cpus', '?')} cpus")
    lines.append("ratios = peer ns / ours ns; wall: medians of wall-clock batches, min: fastest batches, cpu: medians of thread CPU time")
    lines.append(
        f"{'estimator':<22} {'mode':<10} {'disc':<12} {'filters':>7} {'ours ns':>9} {'min..max ns':>17} {'cpu ns':>8}"
        f" {'FP/ours wall':>12} {'min':>6} {'cpu':>6} {'np/ours cpu':>11}"
    )
    for r in navc["results"]:
        ours = r["median_ns"]
        cpu = r.get("cpu_median_ns")
        lines.append(
            f"{r['estimator']:<22} {r['mode']:<10} {r['discretisation']:<12} {r['filters']:>7} {ours:>9.0f} "
            f"{r['min_ns']:>8.0f}..{r['max_ns']:<8.0f} {cpu if cpu is None else round(cpu):>8} "
            f"{ratio(f['median_ns'], ours):>12} {ratio(f['min_ns'], r['min_ns']):>6} {ratio(f['cpu_median_ns'], cpu):>6} {ratio(n['cpu_median_ns'], cpu):>11}"
        )
    for name, t in (("FilterPy predict+update", f), ("numpy predict+update", n)):
        lines.append(f"{name:<53} {t['median_ns']:>9.0f} {t['min_ns']:>8.0f}..{t['max_ns']:<8.0f} {round(t['cpu_median_ns']):>8}")
    kf = next((r for r in navc["results"] if r["estimator"] == "kalman" and r["mode"] == "step_with"), None)
    if kf is not None:
        target = navc.get("target_ns", 1500.0)
        wall = f["median_ns"] / kf["median_ns"]
        cpu = kf.get("cpu_median_ns")
        lines.append(
            f"kalman step_with: {kf['median_ns']:.0f} ns/step (wall median; fastest batch {kf['min_ns']:.0f}; cpu {cpu if cpu is None else round(cpu)}) "
            f"-> target <= {target:.0f} ns {'met' if kf['median_ns'] <= target else 'NOT met'}"
        )
        lines.append(
            f"FilterPy: {f['median_ns']:.0f} ns/step = {wall:.1f}x ours (wall), {ratio(f['min_ns'], kf['min_ns'])}x (fastest), "
            f"{ratio(f['cpu_median_ns'], cpu)}x (cpu) -> target >= 100x {'met' if wall >= 100 else 'NOT met'}; "
            f"numpy: {n['median_ns']:.0f} ns/step = {n['median_ns'] / kf['median_ns']:.1f}x ours (wall), {ratio(n['cpu_median_ns'], cpu)}x (cpu)"
        )
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dump", required=True, help="file written by `navc bench --dump`")
    ap.add_argument("--out", help="write the JSON result here (default: stdout)")
    ap.add_argument("--navc-json", help="navc bench --json output: print the combined table with ratios")
    ap.add_argument("--batches", type=int, default=31)
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--steps", type=int, default=None, help="steps per batch (default: the whole dumped z sequence)")
    ap.add_argument("--no-timing", action="store_true", help="cross-check only")
    args = ap.parse_args(argv)

    d = load_dump(args.dump)
    check = crosscheck(d)
    result = {"peer": "filterpy+numpy", "versions": versions(), "loadavg": _loadavg(), "dump": str(args.dump), "check": check}
    if not args.no_timing:
        result["timing"] = bench(d, args.warmup, args.batches, args.steps)
    text = json.dumps(result, indent=2)
    if args.out:
        Path(args.out).write_text(text + "\n")
    elif not args.navc_json:
        print(text)

    for who in ("filterpy_vs_ours", "numpy_vs_ours"):
        c = check[who]
        print(
            f"cross-check {who}: {c['k_steps']} steps, max rel dx {c['max_rel_x']:.2e}, max rel dP {c['max_rel_P']:.2e} "
            f"(element-wise {c['max_elementwise_rel_x']:.2e} / {c['max_elementwise_rel_P']:.2e}), rtol {c['rtol']:g}: {'OK' if c['ok'] else 'FAIL'}",
            file=sys.stderr,
        )
    if args.navc_json and "timing" in result:
        with open(args.navc_json) as f:
            navc = json.load(f)
        print(combined_table(navc, result))
    ok = check["filterpy_vs_ours"]["ok"] and check["numpy_vs_ours"]["ok"]
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
