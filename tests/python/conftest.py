"""Make scripts/navros importable for the tests (no install step); the DDS tests run on real rclpy.

Every node, fault, autonomous, parameter, compensation, CLI and harness-DDS test runs once, on
real ROS 2 Jazzy rclpy (Fast DDS) from the venv that scripts/jazzy_env.sh builds (PyPI wheels +
nav_correction_msgs built with rosidl). Those modules are marked `real_rclpy` as a whole
(`pytestmark`), so `python -m pytest tests/python -m real_rclpy` selects exactly them. The test
hands its body to `run_in_netns(...)`, so only the forked child speaks DDS: this process never
calls rclpy.init (it does not even import rclpy). The Cyclone DDS interop suite
(test_cyclone_interop.py, marker `cyclone_interop`) is the one place that speaks Cyclone.

When this pytest runs on an interpreter without rclpy:
- if the venv exists (and NAVC_PYTEST_REEXEC is not set): pytest is started again under the
  venv's python, same arguments;
- else, with NAVC_REQUIRE_RCLPY set (scripts/test.sh, CI): every real_rclpy test FAILS, saying why;
- else: they are skipped, naming scripts/jazzy_env.sh.
"""
import importlib.util
import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPTS = os.path.join(ROOT, "scripts")
if SCRIPTS not in sys.path:
    sys.path.insert(0, SCRIPTS)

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
    config.addinivalue_line("markers", "real_rclpy: runs against real ROS 2 Jazzy rclpy (Fast DDS); fails "
                                       "without it under NAVC_REQUIRE_RCLPY=1, else skips")
    config.addinivalue_line("markers", "cyclone_interop: the Cyclone DDS (rmw_cyclonedds_cpp's wire) interop "
                                       "suite, tests/python/test_cyclone_interop.py")
    if (rclpy_available() or os.environ.get(_REEXEC)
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


def _need_rclpy():
    if not rclpy_available():
        if os.environ.get("NAVC_REQUIRE_RCLPY"):
            pytest.fail(f"NAVC_REQUIRE_RCLPY is set but {_why_no_rclpy()}", pytrace=False)
        pytest.skip(_why_no_rclpy())


@pytest.fixture(autouse=True)
def _real_rclpy_present(request):
    """A real_rclpy test without rclpy: fails under NAVC_REQUIRE_RCLPY, else skips."""
    if request.node.get_closest_marker("real_rclpy") is not None:
        _need_rclpy()


@pytest.fixture
def backend():
    """Kept for callers written against the two-backend suite: always 'rclpy' (one variant; a
    test taking it is real_rclpy whether or not its module is marked)."""
    _need_rclpy()
    return "rclpy"
