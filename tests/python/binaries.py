"""Where the tests find the binaries: $NAVC_BIN (navc) / $NAVC_BIN_DIR, else target/{release,debug}."""

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def navc_binary() -> Path:
    if os.environ.get("NAVC_BIN"):
        p = Path(os.environ["NAVC_BIN"])
        if not p.is_file():
            pytest.fail(f"NAVC_BIN={p} does not exist")
        return p
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    if not target.is_absolute():
        target = ROOT / target
    for profile in ("release", "debug"):
        p = target / profile / "navc"
        if p.is_file():
            return p
    pytest.skip(f"no navc binary (NAVC_BIN unset, none under {target}/release or {target}/debug): "
                "build it with `cargo build --release --no-default-features --bin navc`")
