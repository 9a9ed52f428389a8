#!/usr/bin/env python3
"""GMDH forecast benchmark (issue 11): our GMDH (`navc gmdh`) vs the PyPI `gmdh` package
(COMBI, MULTI, MIA, RIA) vs a plain least-squares harmonic fit, on the same training data and
the same forecast points, in one run; plus the trend-reservation experiment (an abrupt drift
step inside the history, with vs without reservation).

Every method sees the same history (t <= T, 1 Hz, 3600 s) and forecasts the same 1200 points
(t > T). The PyPI package and the LS fit are given X = the basis our GMDH uses (src/forecast/
gmdh.rs `Basis::ins_errors`), evaluated at tau = t - T:
  (tau/span)^1..3, sin/cos(w0 tau), sin/cos(u tau), sin/cos((w0 + u sin lat) tau), sin/cos((w0 - u sin lat) tau)
with w0 = sqrt(9.81/6.371e6) (Schuler), u = 7.292115e-5 (Earth rate), span = tau_last - tau_first.

The PyPI package runs in a worker process (`--worker`), one per (series, method), started with
`--pypi-python` (default: this interpreter): gmdh 1.0.3's extension is built with a pybind11
that crashes (SIGSEGV) on any array under numpy >= 2, so scripts/bench_gmdh.sh gives it a venv
with numpy 1.26.4. If the package cannot be imported or its probe fit crashes, the PyPI rows are
skipped with a message.

Usage: python3 scripts/bench_gmdh.py [--navc target/release/navc] [--out docs/results/gmdh_bench.md]
                                     [--pypi-python PATH] [--repeat 3]
"""

import argparse
import datetime
import json
import math
import os
import platform
import re
import subprocess
import sys
import tempfile
import time

# single-threaded BLAS (ours and the PyPI package fit on one thread too): on 2 shared cores a
# threaded lstsq mostly measures contention
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# the model constants of the crate (src/model.rs) and of the CLI's basis
G, R_EARTH, U_EARTH = 9.81, 6.371e6, 7.292115e-5
W0 = math.sqrt(G / R_EARTH)

HIST_S, FORE_S, TEST_S = 3600.0, 1200.0, 600.0
HORIZONS = (300, 600, 1200)
EXTRA_SCENARIOS = ("outage_ramp", "outage_gsens", "outage_dateline")  # first two that run
DVX, DVY = 0, 1  # src/sim/ins_errors.rs truth_idx

# PyPI methods: (label, class, fit kwargs builder); the held-out part is the last TEST_S of the
# history, as for ours (test_size = 600/3600; the package splits without shuffling: the tail).
PYPI_METHODS = ("COMBI", "COMBI+refit", "MULTI", "MIA", "RIA")


def basis_columns(tau, span, lat_rad):
    """The columns of Basis::ins_errors (without the constant), one per basis function."""
    s = tau / max(span, 1.0)
    wf = abs(U_EARTH * math.sin(lat_rad))
    cols = [s, s**2, s**3]
    omegas = [W0, U_EARTH]
    if wf > 1e-9:
        omegas += [W0 + wf, max(W0 - wf, 1e-9)]
    for w in omegas:
        cols += [np.sin(w * tau), np.cos(w * tau)]
    return np.column_stack(cols)


# ---------------------------------------------------------------------------------------------
# worker: one PyPI gmdh method on one series (runs under --pypi-python)


def worker(inp, out, method, repeat):
    d = np.load(inp)
    xh, yh, xf = d["xh"], d["yh"], d["xf"]
    res = {"method": method}
    try:
        import gmdh  # noqa: F401  (the probe/import failure is reported by the caller)
    except Exception as e:  # pragma: no cover - reported as a skip
        res["error"] = f"import gmdh failed: {e!r}"
        json.dump(res, open(out, "w"))
        return
    test_size = float(d["test_size"])
    crit = gmdh.Criterion(gmdh.CriterionType.REGULARITY)
    lin = gmdh.PolynomialType.LINEAR
    if method == "PROBE":
        m = gmdh.Combi().fit(np.array([[1.0, 2], [3, 4], [5, 6], [7, 8], [9, 10]]), np.array([3.0, 5, 7, 9, 11]))
        res["ok"] = m.get_best_polynomial()
        res["version"] = getattr(gmdh, "__version__", "?")
        res["numpy"] = np.__version__
        json.dump(res, open(out, "w"))
        return

    def make():
        if method in ("COMBI", "COMBI+refit"):
            return lambda: gmdh.Combi().fit(xh, yh, criterion=crit, test_size=test_size)
        if method == "MULTI":
            return lambda: gmdh.Multi().fit(xh, yh, criterion=crit, k_best=3, test_size=test_size)
        if method == "MIA":
            return lambda: gmdh.Mia().fit(xh, yh, criterion=crit, k_best=9, polynomial_type=lin, test_size=test_size)
        if method == "RIA":
            return lambda: gmdh.Ria().fit(xh, yh, criterion=crit, k_best=3, polynomial_type=lin, test_size=test_size)
        raise SystemExit(f"unknown method {method}")

    fit = make()
    best, model = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        model = fit()
        best = min(best, time.perf_counter() - t0)
    poly = model.get_best_polynomial()
    if method == "COMBI+refit":
        # the package keeps the coefficients of the training part (the first 5/6 of the
        # history); re-estimate the selected structure on the whole history, as ours does
        t0 = time.perf_counter()
        used = sorted({int(k) - 1 for k in re.findall(r"x(\d+)", poly)})
        a = np.column_stack([np.ones(len(yh))] + [xh[:, k] for k in used])
        c = np.linalg.lstsq(a, yh, rcond=None)[0]
        best += time.perf_counter() - t0
        yf = np.column_stack([np.ones(len(xf))] + [xf[:, k] for k in used]) @ c
        res["used"] = used
    else:
        yf = model.predict(xf)
    res.update(fit_ms=best * 1e3, forecast=np.asarray(yf, float).ravel().tolist(), polynomial=poly)
    json.dump(res, open(out, "w"))


def run_worker(py, inp, method, repeat, tmp):
    out = os.path.join(tmp, f"w_{method}_{os.path.basename(inp)}.json")
    cmd = [py, os.path.abspath(__file__), "--worker", inp, out, method, "--repeat", str(repeat)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if p.returncode != 0 or not os.path.exists(out):
        sig = f" (signal {-p.returncode})" if p.returncode < 0 else ""
        return {"method": method, "error": f"worker exited {p.returncode}{sig}: {p.stderr.strip()[-300:]}"}
    return json.load(open(out))


# ---------------------------------------------------------------------------------------------
# series


def sim_series(navc, scenario, tmp):
    """True INS velocity errors (east, north) of the free INS, 1 Hz, 4800 s."""
    path = os.path.join(ROOT, "config", "scenarios", f"{scenario}.yaml")
    log = os.path.join(tmp, f"{scenario}.jsonl")
    cmd = [navc, "simulate", "--scenario", path, "--rate", "1", "--duration", str(HIST_S + FORE_S), "--out", log]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if p.returncode != 0:
        raise RuntimeError(p.stderr.strip()[-300:])
    t, e, n = [], [], []
    lat = None
    with open(log) as f:
        hdr = json.loads(f.readline())
        lat = float(hdr["scenario"]["start"]["lat_deg"])
        for line in f:
            if not line.startswith('{"kind":"truth"'):
                continue
            r = json.loads(line)
            t.append(r["nav"]["t_s"])
            x = r["errors"]["x"]
            e.append(x[DVX])
            n.append(x[DVY])
    os.remove(log)
    t = np.array(t)
    if len(t) < 2 or np.median(np.diff(t)) > 1.0 + 1e-9:
        raise RuntimeError("truth records are not at 1 Hz")
    return t, np.array(e), np.array(n), lat


def synthetic(seed=11, change_at=None, lat_deg=55.0):
    """Schuler + Earth-rate harmonics + a slow ramp + white noise (m/s), 1 Hz; with change_at,
    a drift step from then on: R·Δε·(1 − cos w0 (t − t_c)) plus a ramp."""
    t = np.arange(1.0, HIST_S + FORE_S + 1.0)
    rng = np.random.default_rng(seed)
    y = 0.60 * np.sin(W0 * t + 0.7) + 0.35 * np.sin(U_EARTH * t + 1.9) + 0.05 + 4.0e-5 * t
    y = y + rng.normal(0.0, 0.02, t.size)
    if change_at is not None:
        d_eps = 1.5e-7  # rad/s, ≈ 0.03 °/h
        tc = t - change_at
        on = tc >= 0
        y = y + on * (R_EARTH * d_eps * (1.0 - np.cos(W0 * np.maximum(tc, 0.0))) + 6.0e-5 * np.maximum(tc, 0.0))
    return t, y, lat_deg


# ---------------------------------------------------------------------------------------------
# methods


def run_ours(navc, t, y, T, lat_deg, tmp, name, extra=(), repeat=3):
    csv = os.path.join(tmp, f"{name}.csv")
    with open(csv, "w") as f:
        f.write("t_s,y\n")
        for ti, yi in zip(t, y):
            # the forecast rows carry no truth: nothing after T can leak into the fit
            f.write(f"{ti:.3f},{(yi if ti <= T else 0.0):.12e}\n")
    cmd = [navc, "gmdh", "--csv", csv, "--train-until", f"{T}", "--test-s", f"{TEST_S}", "--lat-deg", f"{lat_deg}", "--repeat", str(repeat), *extra]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: {p.stderr.strip()[-300:]}")
    j = json.loads(p.stdout)
    fc = np.array(j["forecast"])
    return j, fc[:, 1]


def run_ls(xh, yh, xf, repeat=3, cols=None):
    a = np.column_stack([np.ones(len(yh)), xh if cols is None else xh[:, cols]])
    af = np.column_stack([np.ones(len(xf)), xf if cols is None else xf[:, cols]])
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        c = np.linalg.lstsq(a, yh, rcond=None)[0]
        best = min(best, time.perf_counter() - t0)
    return best * 1e3, af @ c, float(np.linalg.cond(a))


def rmse_h(tf, T, err):
    return [float(np.sqrt(np.mean(err[(tf > T) & (tf <= T + h)] ** 2))) for h in HORIZONS]


def rows_to_within(row_stats, tol=0.10):
    best = [r["best"] for r in row_stats]
    final = min(best)
    for r, b in zip(row_stats, best):
        if b <= final * (1.0 + tol):
            return r["row"], final
    return row_stats[-1]["row"], final


# ---------------------------------------------------------------------------------------------


def fmt(x, p=4):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return f"{x:.{p}g}"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--navc", default=os.path.join(ROOT, "target", "release", "navc"))
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "results", "gmdh_bench.md"))
    ap.add_argument("--pypi-python", default=sys.executable, help="interpreter with the PyPI gmdh package (and numpy < 2)")
    ap.add_argument("--repeat", type=int, default=3, help="fits per method; the fastest is reported")
    ap.add_argument("--worker", nargs=3, metavar=("IN", "OUT", "METHOD"), help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        worker(*a.worker, a.repeat)
        return 0

    wall0 = time.perf_counter()
    tmp = tempfile.mkdtemp(prefix="bench_gmdh_")
    md = []
    say = md.append

    # -- the PyPI package: probe in a worker (a crash must not take the benchmark down)
    probe_in = os.path.join(tmp, "probe.npz")
    np.savez(probe_in, xh=np.zeros((1, 1)), yh=np.zeros(1), xf=np.zeros((1, 1)), test_size=0.5)
    probe = run_worker(a.pypi_python, probe_in, "PROBE", 1, tmp)
    if "error" in probe:
        pypi_note = (
            f"PyPI `gmdh` skipped: {probe['error']} (interpreter {a.pypi_python}). gmdh 1.0.3 needs numpy < 2 "
            "(its pybind11 extension segfaults under numpy 2.x); scripts/bench_gmdh.sh sets up a venv with numpy 1.26.4."
        )
        print(f"bench_gmdh: {pypi_note}", file=sys.stderr)
        pypi = False
    else:
        where = os.path.relpath(a.pypi_python, ROOT) if os.path.abspath(a.pypi_python).startswith(ROOT) else a.pypi_python
        pypi_note = f"PyPI `gmdh` {probe['version']} under numpy {probe['numpy']} ({where})"
        pypi = True

    # -- series
    series = []  # (name, t, y, T, lat_deg, note)
    try:
        t, e, n, lat = sim_series(a.navc, "gnss_outage", tmp)
        series.append(("gnss_outage δv_E", t, e, HIST_S, lat, "simulator truth, x[DVX]"))
        series.append(("gnss_outage δv_N", t, n, HIST_S, lat, "simulator truth, x[DVY]"))
    except Exception as ex:
        print(f"bench_gmdh: gnss_outage failed: {ex}", file=sys.stderr)
    extra_done = 0
    for sc in EXTRA_SCENARIOS:
        if extra_done >= 2 or not os.path.exists(os.path.join(ROOT, "config", "scenarios", f"{sc}.yaml")):
            continue
        try:
            t, e, n, lat = sim_series(a.navc, sc, tmp)
            series.append((f"{sc} δv_E", t, e, HIST_S, lat, "simulator truth, x[DVX]"))
            extra_done += 1
        except Exception as ex:
            print(f"bench_gmdh: scenario {sc} skipped: {ex}", file=sys.stderr)
    t, y, lat = synthetic()
    series.append(("synthetic", t, y, HIST_S, lat, "Schuler + Earth rate + ramp + noise σ 0.02"))
    t, y, lat = synthetic(change_at=2400.0)
    series.append(("synthetic + drift step @2400 s", t, y, HIST_S, lat, "+ R·Δε(1−cos ω0(t−2400)) + ramp"))

    # -- the comparison
    results = {}  # name -> list of (method, fit_ms, rmse[3], note)
    details = {}
    for name, t, y, T, lat_deg, _ in series:
        hist = t <= T
        tf = t[~hist]
        tau_h, tau_f = t[hist] - T, tf - T
        span = tau_h[-1] - tau_h[0]
        xh = basis_columns(tau_h, span, math.radians(lat_deg))
        xf = basis_columns(tau_f, span, math.radians(lat_deg))
        yh, yf = y[hist], y[~hist]
        rows = []
        slug = re.sub(r"[^a-z0-9]+", "_", name.lower())
        j, fc = run_ours(a.navc, t, y, T, lat_deg, tmp, slug, repeat=a.repeat)
        fam = "+".join(f[:3] for f in j["families"])
        rows.append(("ours (GMDH)", j["fit_ms"], rmse_h(tf, T, fc - yf), f"depth {j['rows']}/{j['rows_run']} rows, {fam}"))
        ours_ms = j["fit_ms"]
        details[name] = {"ours": j}
        j2, fc2 = run_ours(a.navc, t, y, T, lat_deg, tmp, slug + "_nores", ["--no-reservation"], repeat=a.repeat)
        fam2 = "+".join(f[:3] for f in j2["families"])
        rows.append(("ours, no reservation", j2["fit_ms"], rmse_h(tf, T, fc2 - yf), f"depth {j2['rows']}/{j2['rows_run']} rows, {fam2}"))
        if pypi:
            inp = os.path.join(tmp, f"{slug}.npz")
            np.savez(inp, xh=xh, yh=yh, xf=xf, test_size=TEST_S / (T - t[0] + 1.0))
            for m in PYPI_METHODS:
                r = run_worker(a.pypi_python, inp, m, a.repeat, tmp)
                if "error" in r:
                    print(f"bench_gmdh: {name}: PyPI {m} failed: {r['error']}", file=sys.stderr)
                    rows.append((f"PyPI {m}", None, [None] * 3, "failed: " + r["error"][:80]))
                    continue
                terms = len(set(re.findall(r"x(\d+)", r["polynomial"])))
                rows.append((f"PyPI {m}", r["fit_ms"], rmse_h(tf, T, np.array(r["forecast"]) - yf), f"{terms} basis columns used"))
                details[name][m] = r["polynomial"]
        ls_ms, ls_fc, cond = run_ls(xh, yh, xf, a.repeat)
        rows.append(("LS harmonic (all 11 columns)", ls_ms, rmse_h(tf, T, ls_fc - yf), f"cond {cond:.1e}"))
        # a better-posed LS for context: 1, τ, τ², Schuler only
        ls2_ms, ls2_fc, cond2 = run_ls(xh, yh, xf, a.repeat, cols=[0, 1, 3, 4])
        rows.append(("LS [1, s, s², Schuler]", ls2_ms, rmse_h(tf, T, ls2_fc - yf), f"cond {cond2:.1e}"))
        results[name] = (rows, ours_ms)

    # -- reservation experiment
    resv = []
    for tc in (1800.0, 2400.0, 3000.0):
        t, y, lat = synthetic(change_at=tc)
        tf, yf = t[t > HIST_S], y[t > HIST_S]
        for label, extra in (("with", []), ("without", ["--no-reservation"])):
            j, fc = run_ours(a.navc, t, y, HIST_S, lat, tmp, f"resv_{int(tc)}_{label}", extra, repeat=1)
            need, final = rows_to_within(j["row_stats"])
            resv.append((tc, label, j, need, final, rmse_h(tf, HIST_S, fc - yf)))
    # the same without a change, for reference
    t, y, lat = synthetic()
    ref = {}
    for label, extra in (("with", []), ("without", ["--no-reservation"])):
        j, fc = run_ours(a.navc, t, y, HIST_S, lat, tmp, f"resv_none_{label}", extra, repeat=1)
        need, final = rows_to_within(j["row_stats"])
        ref[label] = (j, need, final, rmse_h(t[t > HIST_S], HIST_S, fc - y[t > HIST_S]))

    wall = time.perf_counter() - wall0

    # -- Markdown
    say("# GMDH forecast benchmark")
    say("")
    say(f"- Command: `bash scripts/bench_gmdh.sh` (= `python3 scripts/bench_gmdh.py --pypi-python {os.path.relpath(a.pypi_python, ROOT) if a.pypi_python.startswith(ROOT) else a.pypi_python}`), {a.repeat} fits per method, the fastest reported")
    say(f"- Date: {datetime.datetime.now().astimezone().strftime('%Y-%m-%d %H:%M %Z')}; wall time {wall:.1f} s")
    say(f"- Machine: {platform.machine()}, {os.cpu_count()} shared cores, Python {platform.python_version()}, numpy {np.__version__}. "
        "Timings are indicative: compare ratios within the same run (all fits single-threaded).")
    say(f"- {pypi_note}")
    say(f"- Data: 1 Hz; history t ∈ [1, {HIST_S:.0f}] s, forecast t ∈ ({HIST_S:.0f}, {HIST_S + FORE_S:.0f}] s (τ = t − {HIST_S:.0f}). "
        f"Every method gets the same history and forecasts the same {FORE_S:.0f} points.")
    say("- Basis (all methods): (τ/span)^1..3, sin/cos ω0τ (Schuler), sin/cos uτ (Earth rate), sin/cos (ω0 ± u·sin φ)τ (Foucault); "
        "φ = the scenario's start latitude (55° for the synthetic series).")
    say(f"- ours: `navc gmdh --train-until {HIST_S:.0f} --test-s {TEST_S:.0f}` (criterion combined = regularity + 0.5·unbiasedness, "
        "pairs y = a0 + a1·u + a2·v, no products), selected on the last 600 s, structure re-estimated on the whole history; fit time = the CLI's `fit_ms`.")
    say(f"- PyPI `gmdh`: criterion REGULARITY, test_size = {TEST_S:.0f}/{HIST_S:.0f} (the package splits without shuffling: the last 600 s, as ours); "
        "MULTI k_best 3; MIA LINEAR (w0 + w1·x1 + w2·x2, as ours), k_best 9 (≈ our 9 survivors of row 1); RIA LINEAR, k_best 3. "
        "The package keeps the coefficients fitted on the training part (the first 3000 s); `COMBI+refit` re-estimates the COMBI-selected columns on the whole history (lstsq, timed with the fit). "
        "Fit time = time.perf_counter around `fit` (in a worker process).")
    say("- LS: numpy lstsq of y on [1, all basis columns] over the whole history (the reference of the ratios); "
        "`LS [1, s, s², Schuler]` is a better-posed fit for context.")
    say("- RMSE in m/s over the first 300 / 600 / 1200 s of the forecast; ratio = RMSE / RMSE of LS (all columns); time ratio = fit time / ours.")
    say("")
    for name, t, y, T, lat_deg, note in series:
        rows, ours_ms = results[name]
        ls = next(r for r in rows if r[0].startswith("LS harmonic"))
        say(f"## {name}")
        say("")
        say(f"{note}; φ = {lat_deg:g}°; history RMS {np.sqrt(np.mean(y[t <= T] ** 2)):.3g} m/s.")
        say("")
        say("| method | RMSE 300 s | RMSE 600 s | RMSE 1200 s | ratio to LS 300 / 600 / 1200 | fit ms | time / ours | note |")
        say("|---|---:|---:|---:|---|---:|---:|---|")
        for m, ms, r, nt in rows:
            ratio = " / ".join(fmt(x / l, 3) if x is not None and l > 0 else "—" for x, l in zip(r, ls[2]))
            tr = fmt(ms / ours_ms, 3) if ms is not None and ours_ms > 0 else "—"
            say(f"| {m} | {fmt(r[0])} | {fmt(r[1])} | {fmt(r[2])} | {ratio} | {fmt(ms, 3)} | {tr} | {nt} |")
        say("")

    say("## Trend reservation after an abrupt change")
    say("")
    say("Synthetic series with a drift step (Δε = 1.5e-7 rad/s: R·Δε·(1 − cos ω0(t − t_c)) + 6e-5 m/s² ramp) at t_c; "
        "ours with and without `--no-reservation`. *rows to 10 %* = the first row whose best criterion is within 10 % of the "
        "best over all rows of that run; *rows to common 10 %* = the first row within 10 % of the better final criterion of the pair "
        "(with / without) at that change position, *never* if the run stops short of it; *best per row* = `row_stats[].best` (the combined criterion).")
    say("")
    say("| change at | reservation | rows run | depth | rows to 10 % | rows to common 10 % | final criterion | RMSE 300 s | RMSE 600 s | RMSE 1200 s | families | best per row |")
    say("|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---|")
    allruns = [(tc, label, j, need, final, r) for tc, label, j, need, final, r in resv]
    allruns += [(None, label, ref[label][0], ref[label][1], ref[label][2], ref[label][3]) for label in ("with", "without")]
    for tc, label, j, need, final, r in allruns:
        # the common target: within 10 % of the better final of the pair (with / without)
        target = 1.1 * min(f for c, _, _, _, f, _ in allruns if c == tc)
        hit = next((rs["row"] for rs in j["row_stats"] if rs["best"] <= target), None)
        bests = ", ".join(f"{rs['best']:.3g}" for rs in j["row_stats"])
        fam = "+".join(f[:3] for f in j["families"])
        where = "none" if tc is None else f"{tc:.0f} s"
        say(f"| {where} | {label} | {j['rows_run']} | {j['rows']} | {need} | {hit if hit is not None else 'never'} | {final:.4g} | {fmt(r[0])} | {fmt(r[1])} | {fmt(r[2])} | {fam} | {bests} |")
    say("")
    say("Stop reasons: " + "; ".join(f"{tc:.0f} s {label}: {j['stop']}" for tc, label, j, *_ in resv))
    say("")
    say("## Selected models (PyPI)")
    say("")
    say("Columns: x1–x3 = s, s², s³ (s = τ/span); x4, x5 = sin, cos ω0τ; x6, x7 = sin, cos uτ; "
        "x8, x9 = sin, cos (ω0 + u·sin φ)τ; x10, x11 = sin, cos (ω0 − u·sin φ)τ.")
    say("")
    for name in results:
        for m in PYPI_METHODS:
            p = details[name].get(m)
            if p and m in ("COMBI", "MULTI"):
                say(f"- {name}, {m}: `{p.strip()}`")
    say("")

    text = "\n".join(md)
    print(text)
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, "w") as f:
        f.write(text)
    print(f"bench_gmdh: wrote {os.path.relpath(a.out, ROOT)} in {wall:.1f} s", file=sys.stderr)
    for f in os.listdir(tmp):
        os.remove(os.path.join(tmp, f))
    os.rmdir(tmp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
