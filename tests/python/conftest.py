"""Make scripts/navros importable for the harness tests (no install step), and run the node
integration tests on both DDS backends.

`backend` fixture: every test that takes it runs twice, as test_x[cyclonedds] (PyPI Cyclone DDS
speaking the ROS 2 wire format) and test_x[rclpy] (real ROS 2 Jazzy rclpy on Fast DDS, marked
`real_rclpy`: `python3 -m pytest tests/python -m real_rclpy` runs exactly those). The test hands
it to `run_in_netns(..., backend=backend)`, so only the forked child speaks DDS: this process
never calls rclpy.init (it does not even import rclpy).

Real rclpy comes from the venv that scripts/jazzy_env.sh builds (PyPI wheels + nav_correction_msgs
built with rosidl). When this pytest runs on an interpreter without rclpy:
- NAVC_REQUIRE_RCLPY set (scripts/test.sh, CI): the rclpy variants fail, saying why;
- else, if that venv exists: pytest is started again under the venv's python, same arguments;
- else: the rclpy variants are skipped, naming scripts/jazzy_env.sh.
"""
import importlib.util
import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPTS = os.path.join(ROOT, "scripts")
if SCRIPTS not in sys.path:
    sys.path.insert(0, SCRIPTS)

# A test that does not take `backend` speaks Cyclone DDS (as before real rclpy was in the suite),
# also under the venv's python where rclpy would be navros's default; `backend=` overrides it in
# the child.
os.environ.setdefault("NAVROS_BACKEND", "cyclonedds")

JAZZY_VENV = os.environ.get("NAVC_JAZZY_VENV") or os.path.join(ROOT, "target", "jazzy-venv")
if not os.path.isabs(JAZZY_VENV):
    JAZZY_VENV = os.path.join(ROOT, JAZZY_VENV)
JAZZY_PY = os.path.join(JAZZY_VENV, "bin", "python")
_REEXEC = "NAVC_PYTEST_REEXEC"


def rclpy_available() -> bool:
    """rclpy and our generated messages are importable here (looked up, not imported)."""
    return all(importlib.util.find_spec(m) is not None for m in ("rclpy", "nav_correction_msgs"))


def _why_no_rclpy() -> str:
    return (f"real rclpy is not importable by {sys.executable} (no rclpy / nav_correction_msgs); build the "
            f"ROS 2 Jazzy venv with scripts/jazzy_env.sh (then `{JAZZY_PY} -m pytest ...`, or plain "
            f"`python3 -m pytest ...`, which switches to it)")


def pytest_configure(config):
    config.addinivalue_line("markers", "real_rclpy: runs against real ROS 2 Jazzy rclpy (Fast DDS), the "
                                       "[rclpy] variant of a test taking the `backend` fixture")
    if (rclpy_available() or os.environ.get("NAVC_REQUIRE_RCLPY") or os.environ.get(_REEXEC)
            or not os.access(JAZZY_PY, os.X_OK) or os.path.realpath(sys.prefix) == os.path.realpath(JAZZY_VENV)):
        return
    # pytest again under the venv's python. Global output capture is already on (it redirected
    # fds 1 and 2 to temporary files before this conftest was imported): restore them first.
    capman = config.pluginmanager.getplugin("capturemanager")
    if capman is not None:
        capman.stop_global_capturing()
    args = list(config.invocation_params.args)
    print(f"tests/python/conftest.py: no rclpy in {sys.executable}; running pytest under {JAZZY_PY}",
          file=sys.stderr, flush=True)
    sys.stdout.flush()
    os.environ[_REEXEC] = "1"
    os.chdir(str(config.invocation_params.dir))
    os.execv(JAZZY_PY, [JAZZY_PY, "-m", "pytest", *args])


@pytest.fixture(params=["cyclonedds", pytest.param("rclpy", marks=pytest.mark.real_rclpy)])
def backend(request):
    """The navros backend of the test's DDS child: 'cyclonedds' or 'rclpy' (see the module doc)."""
    if request.param == "rclpy" and not rclpy_available():
        if os.environ.get("NAVC_REQUIRE_RCLPY"):
            pytest.fail(f"NAVC_REQUIRE_RCLPY is set but {_why_no_rclpy()}", pytrace=False)
        pytest.skip(_why_no_rclpy())
    return request.param
