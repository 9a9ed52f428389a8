"""Independent check of our Riccati solvers (src/analysis/lqr.rs) against SciPy (issue 5).

`navc analyze lqr --system FILE.json --json` solves the DARE (structure-preserving doubling + Hewer
steps) or the CARE (Hamiltonian sign function + Newton–Kleinman) for the matrices in the file; SciPy's
`solve_discrete_are` / `solve_continuous_are` (ordered QZ, a different algorithm) must agree to a
relative 1e-9 in the Frobenius norm, on seeded random systems and on the lateral model (4.4.1) both
continuous and ZOH-discretised (its matrices are taken from navc's own JSON, so both sides solve the
same problem). The gain and the literal recursion (4.4.9) are checked too, and the printed
(wrong-sign, DIGEST T55) recursion must blow up within 100 steps on the lateral model.

The navc binary: $NAVC_BIN, else target/release/navc, else target/debug/navc (under
$CARGO_TARGET_DIR when set). Build it first: `cargo build --no-default-features --bin navc`.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

try:
    import numpy as np
    import scipy.linalg as sla
except ImportError as e:  # a missing peer is a broken setup, not a reason to skip the check
    raise ImportError(f"{e}: install the peers with `pip install -r scripts/requirements.txt`") from e

ROOT = Path(__file__).resolve().parents[2]
REL_TOL = 1e-9


from binaries import navc_binary as _navc_binary  # noqa: E402


def _navc(*args: str) -> dict:
    out = subprocess.run([str(_navc_binary()), "analyze", "lqr", *args, "--json"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, f"navc failed ({out.returncode}): {out.stderr}"
    return json.loads(out.stdout)


def _rel(x, ref) -> float:
    return float(np.linalg.norm(np.asarray(x) - ref) / np.linalg.norm(ref))


def _random_system(seed: int, n: int, m: int, discrete: bool):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, n))
    if discrete:
        # spectral radius 1.2: some modes unstable, so the DARE is not trivial
        a *= 1.2 / max(abs(np.linalg.eigvals(a)))
    b = rng.normal(size=(n, m))
    c = rng.normal(size=(n, n))
    q = c @ c.T / n
    d = rng.normal(size=(m, m))
    r = d @ d.T + np.eye(m)
    return a, b, q, r


def _write(tmp_path, name, **mats):
    p = tmp_path / name
    p.write_text(json.dumps({k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in mats.items()}))
    return p


CASES = [(11, 2, 1), (12, 3, 1), (13, 4, 2), (14, 6, 2), (15, 8, 3)]


@pytest.mark.parametrize("seed,n,m", CASES)
def test_dare_random_matches_scipy(tmp_path, seed, n, m):
    a, b, q, r = _random_system(seed, n, m, discrete=True)
    doc = _navc("--system", str(_write(tmp_path, "sys.json", a=a, b=b, q=q, r=r, discrete=True)))
    ref = sla.solve_discrete_are(a, b, q, r)
    g = np.array(doc["riccati"]["gamma"])
    assert _rel(g, ref) <= REL_TOL
    k_ref = np.linalg.solve(r + b.T @ ref @ b, b.T @ ref @ a)
    assert _rel(doc["riccati"]["gain"], k_ref) <= REL_TOL
    assert doc["riccati"]["closed_loop_stability"] == "stable"
    # the literal (4.4.9), corrected sign, run to convergence lands on the same Γ
    rec = doc["recursion"]["corrected"]
    assert rec["converged"] and rec["rel_diff_to_dare"] <= 1e-9


@pytest.mark.parametrize("seed,n,m", CASES)
def test_care_random_matches_scipy(tmp_path, seed, n, m):
    a, b, q, r = _random_system(seed + 100, n, m, discrete=False)
    doc = _navc("--system", str(_write(tmp_path, "sys.json", a=a, b=b, q=q, r=r)))
    ref = sla.solve_continuous_are(a, b, q, r)
    assert _rel(doc["riccati"]["gamma"], ref) <= REL_TOL
    assert _rel(doc["riccati"]["gain"], np.linalg.solve(r, b.T @ ref)) <= REL_TOL
    assert doc["riccati"]["closed_loop_stability"] == "stable"


def test_dare_of_zoh_discretised_random_matches_scipy(tmp_path):
    a, b, q, r = _random_system(21, 4, 1, discrete=False)
    doc = _navc("--system", str(_write(tmp_path, "sys.json", a=a, b=b, q=q, r=r)), "--discrete", "--dt", "0.1")
    phi, bd = np.array(doc["system"]["a"]), np.array(doc["system"]["b"])
    # our ZOH equals SciPy's expm of the augmented matrix
    big = np.zeros((5, 5))
    big[:4, :4], big[:4, 4:] = a * 0.1, b * 0.1
    e = sla.expm(big)
    assert _rel(phi, e[:4, :4]) <= 1e-12 and _rel(bd, e[:4, 4:]) <= 1e-12
    ref = sla.solve_discrete_are(phi, bd, np.array(doc["system"]["q"]), np.array(doc["system"]["r"]))
    assert _rel(doc["riccati"]["gamma"], ref) <= REL_TOL


def test_lateral_discrete_matches_scipy_and_printed_sign_diverges():
    doc = _navc("--model", "lateral", "--discrete", "--dt", "0.05")
    s = doc["system"]
    ref = sla.solve_discrete_are(np.array(s["a"]), np.array(s["b"]), np.array(s["q"]), np.array(s["r"]))
    assert _rel(doc["riccati"]["gamma"], ref) <= REL_TOL
    assert doc["recursion"]["corrected"]["converged"]
    assert doc["recursion"]["corrected"]["rel_diff_to_dare"] <= 1e-9
    printed = doc["recursion"]["printed"]
    assert printed["blew_up_at"] is not None and printed["blew_up_at"] <= 100


def test_lateral_continuous_matches_scipy():
    doc = _navc("--model", "lateral")
    s = doc["system"]
    ref = sla.solve_continuous_are(np.array(s["a"]), np.array(s["b"]), np.array(s["q"]), np.array(s["r"]))
    assert _rel(doc["riccati"]["gamma"], ref) <= REL_TOL
    # the backward RK4 over T − t0 = 20 s is within e^(−2·0.578·20) ≈ 1e-10 of the steady state
    assert doc["finite_horizon"]["rel_diff_to_care"] <= 1e-8
