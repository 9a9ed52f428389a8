"""Independent check of our Kalman step against FilterPy on identical inputs.

`navc bench --quick --dump FILE` writes the platform8 scenario (F, G, Q, H, R, P0, x0, z) and our
Kalman filter's x and P after each of the first K steps; FilterPy's `KalmanFilter` (Joseph update)
and a bare-numpy step run the same K steps here and must agree to a relative 1e-9 (scale-aware:
|Δx_i| ≤ 1e-9·max(|x_i|, √P_ii), |ΔP_ij| ≤ 1e-9·√(P_ii P_jj)).

The navc binary: $NAVC_BIN, else target/release/navc, else target/debug/navc (under
$CARGO_TARGET_DIR when set). Build it first: `cargo build --release --no-default-features --bin navc`.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

try:
    import filterpy  # noqa: F401
    import numpy as np
except ImportError as e:  # a missing peer is a broken setup, not a reason to skip the check
    raise ImportError(f"{e}: install the benchmark peers with `pip install -r scripts/requirements.txt`") from e


def _load_peer_module():
    spec = importlib.util.spec_from_file_location("bench_filterpy", ROOT / "scripts" / "bench_filterpy.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


peer = _load_peer_module()


from binaries import navc_binary as _navc_binary  # noqa: E402


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One quick `navc bench` with a dump; returns (navc JSON, dump)."""
    navc = _navc_binary()
    path = tmp_path_factory.mktemp("bench") / "dump.json"
    out = subprocess.run([str(navc), "bench", "--quick", "--json", "--dump", str(path)], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, f"navc bench failed ({out.returncode}):\n{out.stderr}"
    return json.loads(out.stdout), peer.load_dump(path)


def test_dump_is_complete(run):
    _, d = run
    assert d["F"].shape == (8, 8) and d["G"].shape == (8, 5) and d["Q"].shape == (5, 5)
    assert d["H"].shape == (2, 8) and d["R"].shape == (2, 2) and d["P0"].shape == (8, 8)
    k = d["k_steps"]
    assert k >= 100, "the check must cover enough steps to matter"
    assert d["ours_x"].shape == (k, 8) and d["ours_P"].shape == (k, 8, 8)
    assert len(d["z"]) >= k
    # our G Q Gᵀ and numpy's agree (the python side forms its own from G and Q)
    assert np.max(np.abs(d["Qd"] - peer.process_noise(d))) <= 1e-12 * np.max(np.abs(d["Qd"]))


def test_filterpy_matches_our_kalman_update(run):
    _, d = run
    c = peer.crosscheck(d)["filterpy_vs_ours"]
    assert c["ok"], f"FilterPy differs from ours: {c}"
    assert c["max_rel_x"] <= 1e-9 and c["max_rel_P"] <= 1e-9


def test_numpy_matches_our_kalman_update(run):
    _, d = run
    c = peer.crosscheck(d)["numpy_vs_ours"]
    assert c["ok"], f"numpy differs from ours: {c}"


def test_the_check_can_fail(run):
    """The comparison is not vacuous: a 1e-7 relative change of one variance, or of one state
    component, after the last step is caught."""
    _, d = run
    fx, fp = peer.run_filterpy(d, d["k_steps"])
    bad_p = d["ours_P"].copy()
    bad_p[-1, 4, 4] *= 1 + 1e-7
    assert not peer.compare(d["ours_x"], bad_p, fx, fp)["ok"]
    bad_x = d["ours_x"].copy()
    bad_x[-1, 0] += 1e-7 * max(abs(bad_x[-1, 0]), np.sqrt(d["ours_P"][-1, 0, 0]))
    assert not peer.compare(bad_x, d["ours_P"], fx, fp)["ok"]


def test_navc_json_covers_every_estimator(run):
    navc, _ = run
    names = {r["estimator"] for r in navc["results"]}
    assert names == {"kalman", "seed_adaptive_known_r", "seed_adaptive_excess_w50", "seed_adaptive_literal", "jazwinski_w1", "jazwinski_w50",
                     "jazwinski_thr_w50", "jazwinski_overload", "bank"}
    for r in navc["results"]:
        assert r["median_ns"] > 0 and r["min_ns"] <= r["median_ns"] <= r["max_ns"], r
    bank = [r for r in navc["results"] if r["estimator"] == "bank"]
    assert bank and all(r["filters"] == 125 for r in bank)
    modes = {(r["estimator"], r["mode"], r["discretisation"]) for r in navc["results"]}
    assert ("kalman", "step_with", "exact") in modes
    for disc in ("first_order", "taylor4", "exact"):
        assert ("kalman", "step", disc) in modes
