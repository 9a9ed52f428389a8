"""The ament package (issue 23, item 7): scripts/install_ament.sh into a temporary prefix, and that
prefix looked at the way ROS 2 looks at one — ament_index_python (the PyPI wheel in the Jazzy
venv), ros2run's executable search (lib/<package>/<exe>, executable bit), rclpy importing
nav_correction_msgs from the prefix, the launch file's nodes and parameter files, package.xml. When
a real `ros2` (ros2cli with ros2pkg/ros2run; not on PyPI) is found — $NAVC_ROS2, else on PATH —
`ros2 pkg prefix` / `ros2 run ... --help` run against the prefix too; otherwise that test skips.
No DDS, no network: nothing here starts a participant.
"""

from __future__ import annotations

import ast
import filecmp
import os
import re
import shutil
import subprocess
import sys
import types
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from conftest import rclpy_available

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "install_ament.sh"
PKG = "nav_correction"
EXECUTABLES = ("nav_correction_node", "platform_sim", "navc")

ament_index_python = pytest.importorskip(
    "ament_index_python",
    reason="ament_index_python (PyPI ros-jazzy-ament-index-python, in the venv of scripts/jazzy_env.sh)")
from ament_index_python.packages import get_package_prefix, get_package_share_directory  # noqa: E402
from ament_index_python.resources import get_resource  # noqa: E402


def _bin_dir() -> Path:
    d = Path(os.environ.get("NAVC_BIN_DIR") or ROOT / "target" / "release")
    if not all((d / e).is_file() for e in EXECUTABLES):
        pytest.skip(f"the release binaries are not all in {d} (cargo build --release --bins)")
    return d


def _install(prefix: Path | str, *extra: str, check: bool = True,
             cwd: Path | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    # this interpreter's venv holds rosidl's nav_correction_msgs (scripts/jazzy_env.sh); only read
    env["NAVC_JAZZY_VENV"] = sys.prefix
    cmd = ["bash", str(SCRIPT), "--bin-dir", str(_bin_dir()), *extra, str(prefix)]
    r = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=120)
    if check:
        assert r.returncode == 0, f"{' '.join(cmd)} -> {r.returncode}\n{r.stdout}\n{r.stderr}"
    return r


@pytest.fixture(scope="module")
def prefix(tmp_path_factory) -> Path:
    """A prefix installed once for the module, with nav_correction_msgs when this venv has it."""
    p = tmp_path_factory.mktemp("ament") / "install"
    _install(p, *([] if rclpy_available() else ["--no-msgs"]))
    return p


@pytest.fixture
def on_ament_path(prefix, monkeypatch) -> Path:
    old = os.environ.get("AMENT_PREFIX_PATH")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix) + (os.pathsep + old if old else ""))
    return prefix


def _ros2run_executable_path(package: str, executable: str) -> str | None:
    """ros2run.api.get_executable_path (ros2cli, jazzy): the executable files under
    <get_package_prefix(package)>/lib/<package>, hidden folders skipped, matched by basename."""
    base = os.path.join(get_package_prefix(package), "lib", package)
    found = []
    for dirpath, dirnames, filenames in os.walk(base):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        found += [os.path.join(dirpath, f) for f in sorted(filenames)
                  if os.access(os.path.join(dirpath, f), os.X_OK) and f == executable]
    assert len(found) <= 1, f"ros2run would refuse: several executables named {executable}: {found}"
    return found[0] if found else None


def test_ament_index_finds_the_package_at_the_prefix(on_ament_path):
    prefix = on_ament_path
    assert get_package_prefix(PKG) == str(prefix)
    assert get_package_share_directory(PKG) == str(prefix / "share" / PKG)
    content, where = get_resource("packages", PKG)
    assert (content, where) == ("", str(prefix))
    tree = sorted(str(p.relative_to(prefix)) for p in prefix.rglob("*")
                  if p.is_file() and "nav_correction_msgs" not in str(p))
    print(f"get_package_prefix('{PKG}') = {get_package_prefix(PKG)}; files of {PKG}:", *tree, sep="\n  ")
    assert tree[:4] == ["lib/nav_correction/nav_correction_node", "lib/nav_correction/navc",
                        "lib/nav_correction/platform_sim", "share/ament_index/resource_index/packages/nav_correction"]
    configs = sorted(str(p.relative_to(ROOT / "config")) for p in (ROOT / "config").rglob("*.yaml")
                     if p.parent.name != "launch")
    assert tree[4:] == sorted([f"share/nav_correction/config/{c}" for c in configs]
                              + ["share/nav_correction/launch/demo.launch.py", "share/nav_correction/package.xml"])


def test_ros2run_lookup_finds_each_executable_and_its_help_exits_0(on_ament_path):
    for exe in EXECUTABLES:
        path = _ros2run_executable_path(PKG, exe)
        assert path == str(on_ament_path / "lib" / PKG / exe)
        r = subprocess.run([path, "--help"], capture_output=True, text=True, timeout=30)
        assert r.returncode == 0, f"{exe} --help -> {r.returncode}: {r.stderr}"
        assert re.search(rf"^Usage: {exe} ", r.stdout, re.M), r.stdout[:400]


@pytest.mark.real_rclpy
def test_nav_correction_msgs_import_and_serialize_from_the_prefix(on_ament_path):
    """With PYTHONPATH / LD_LIBRARY_PATH as the script prints them, rclpy uses the prefix's
    generated package and its type-support libraries (not the venv's copy), without DDS."""
    prefix = on_ament_path
    content, where = get_resource("rosidl_interfaces", "nav_correction_msgs")
    assert where == str(prefix)
    assert sorted(line for line in content.splitlines() if line.endswith(".msg")) == \
        sorted(f"msg/{m.name}" for m in (ROOT / "msg").glob("*.msg"))
    site = f"{prefix}/lib/python{sys.version_info[0]}.{sys.version_info[1]}/site-packages"
    env = dict(os.environ, PYTHONPATH=site, LD_LIBRARY_PATH=f"{prefix}/lib:" + os.environ.get("LD_LIBRARY_PATH", ""))
    code = r"""
import sys
from rclpy.serialization import serialize_message, deserialize_message
from nav_correction_msgs.msg import InsSolution
prefix = sys.argv[1]
m = InsSolution()
m.header.frame_id = "map"
m.header.stamp.sec = 12
m.latitude = 0.9
m.velocity.x = 250.0
raw = serialize_message(m)
back = deserialize_message(raw, InsSolution)
assert back == m and back.latitude == 0.9, back
maps = open("/proc/self/maps").read()
libs = sorted({l.split()[-1] for l in maps.splitlines() if "nav_correction_msgs" in l and ".so" in l})
assert libs and all(l.startswith(prefix + "/") for l in libs), libs
print(InsSolution.__module__, sys.modules["nav_correction_msgs"].__file__, len(raw), *libs)
"""
    r = subprocess.run([sys.executable, "-c", code, str(prefix)], env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split()[1].startswith(site + "/nav_correction_msgs/"), r.stdout


def test_launch_file_starts_both_installed_nodes_with_installed_parameters(on_ament_path, monkeypatch):
    """demo.launch.py, run against stand-ins of launch / launch_ros (not on PyPI) that record their
    arguments: two launch_ros Nodes of this package, executables that ros2run finds, the installed
    parameter file, loopback discovery by default, the simulator ending the launch."""
    share = Path(get_package_share_directory(PKG))
    source = (share / "launch" / "demo.launch.py").read_text()
    ast.parse(source)

    class Rec:
        def __init__(self, *args, **kwargs):
            self.kind, self.args, self.kwargs = type(self).__name__, args, kwargs

    class LaunchConfiguration(Rec): pass
    class DeclareLaunchArgument(Rec): pass
    class Shutdown(Rec): pass
    class Node(Rec): pass
    class LaunchDescription(Rec): pass

    mods = {"launch": {"LaunchDescription": LaunchDescription},
            "launch.actions": {"DeclareLaunchArgument": DeclareLaunchArgument, "Shutdown": Shutdown},
            "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration},
            "launch_ros": {}, "launch_ros.actions": {"Node": Node}}
    for name, attrs in mods.items():
        monkeypatch.setitem(sys.modules, name, types.SimpleNamespace(**attrs))
    ns: dict = {}
    exec(compile(source, str(share / "launch" / "demo.launch.py"), "exec"), ns)
    ld = ns["generate_launch_description"]()
    actions = ld.args[0]
    defaults = {a.args[0]: a.kwargs["default_value"] for a in actions if a.kind == "DeclareLaunchArgument"}
    nodes = {a.kwargs["executable"]: a.kwargs for a in actions if a.kind == "Node"}
    assert set(nodes) == {"nav_correction_node", "platform_sim"}
    for exe, kw in nodes.items():
        assert kw["package"] == PKG and kw["name"] == exe
        assert _ros2run_executable_path(PKG, exe) is not None
        (params,) = kw["parameters"]
        assert params.kind == "LaunchConfiguration"
        discovery = kw["additional_env"]["ROS_AUTOMATIC_DISCOVERY_RANGE"]
        assert discovery.kind == "LaunchConfiguration" and defaults[discovery.args[0]] == "LOCALHOST"
    assert defaults[params.args[0]] == str(share / "config" / "demo.yaml")
    assert Path(defaults[params.args[0]]).is_file()
    assert nodes["platform_sim"]["on_exit"].kind == "Shutdown"


def _interface_packages_in_src() -> set[str]:
    """The interface packages whose types the binaries speak: `pkg/msg/Type` / `pkg/srv/Type`
    strings and ServiceTypeName::new("pkg", ...) in src/."""
    found: set[str] = set()
    for f in (ROOT / "src").rglob("*.rs"):
        text = f.read_text()
        found |= set(re.findall(r'"([a-z][a-z0-9_]*)/(?:msg|srv|action)/[A-Z]\w*"', text))
        found |= set(re.findall(r'ServiceTypeName::new\(\s*"([a-z][a-z0-9_]*)"', text))
    return found


def test_package_xml_is_format_3_and_depends_on_the_interfaces_the_nodes_use(on_ament_path):
    path = Path(get_package_share_directory(PKG)) / "package.xml"
    root = ET.parse(path).getroot()
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == PKG
    cargo_version = re.search(r'^version\s*=\s*"([^"]+)"', (ROOT / "Cargo.toml").read_text(), re.M).group(1)
    assert root.findtext("version") == cargo_version
    exec_deps = {e.text for e in root.iter("exec_depend")}
    launch_deps = {"ament_index_python", "launch", "launch_ros"}
    assert exec_deps - launch_deps == _interface_packages_in_src(), \
        "package.xml's exec_depends must name exactly the interface packages used in src/"
    catkin_pkg = pytest.importorskip("catkin_pkg.package")
    pkg = catkin_pkg.parse_package(str(path))  # what colcon / ros2 pkg xml read: validates format 3
    assert pkg.package_format == 3 and pkg.name == PKG


def test_reinstall_replaces_what_an_earlier_install_left(tmp_path):
    p = tmp_path / "install"
    _install("install", "--no-msgs", cwd=tmp_path)  # relative to the caller's folder, not the repo's
    before = sorted(str(f.relative_to(p)) for f in p.rglob("*"))
    (p / "lib" / PKG / "old_tool").write_text("#!/bin/sh\n")
    (p / "lib" / PKG / "old_tool").chmod(0o755)
    (p / "share" / PKG / "config" / "removed.yaml").write_text("{}\n")
    _install(p, "--no-msgs")
    assert sorted(str(f.relative_to(p)) for f in p.rglob("*")) == before


def test_bad_prefix_is_refused_with_a_clear_error(tmp_path):
    foreign = tmp_path / "notes"
    foreign.mkdir()
    (foreign / "todo.txt").write_text("x\n")
    a_file = tmp_path / "a_file"
    a_file.write_text("x\n")
    for prefix, says in ((foreign, "holds no ament index"), (a_file, "is not a folder"), ("/", "PREFIX is /"),
                         (ROOT, "the repository itself"), ("/tmp/a:b", "has a ':'")):
        r = _install(prefix, "--no-msgs", check=False)
        assert r.returncode == 2 and says in r.stderr, (prefix, r.returncode, r.stderr)
    assert (foreign / "todo.txt").read_text() == "x\n" and sorted(os.listdir(foreign)) == ["todo.txt"]


def _ros2() -> str | None:
    return os.environ.get("NAVC_ROS2") or shutil.which("ros2")


@pytest.mark.skipif(_ros2() is None, reason="no `ros2` (ros2cli with ros2pkg and ros2run: not on PyPI; "
                                              "set NAVC_ROS2 or put one on PATH)")
def test_ros2_cli_finds_and_runs_the_installed_package(on_ament_path):
    ros2 = _ros2()
    env = dict(os.environ)

    def run(*args):
        r = subprocess.run([ros2, *args], env=env, capture_output=True, text=True, timeout=60)
        print(f"$ ros2 {' '.join(args)}  -> {r.returncode}\n{r.stdout[:300]}", file=sys.stderr)
        return r

    r = run("pkg", "prefix", PKG)
    assert r.returncode == 0 and r.stdout.strip() == str(on_ament_path), r.stderr
    r = run("pkg", "executables", PKG)
    assert sorted(r.stdout.split()) == sorted([PKG] * 3 + list(EXECUTABLES)), r.stdout
    for exe in EXECUTABLES:
        r = run("run", PKG, exe, "--help")
        assert r.returncode == 0 and re.search(rf"^Usage: {exe} ", r.stdout, re.M), r.stderr



def _ros2_launch() -> str | None:
    """A `ros2` whose `launch` verb loads (ros2launch + launch_ros, which imports composition_interfaces)."""
    ros2 = _ros2()
    if ros2 is None:
        return None
    r = subprocess.run([ros2, "launch", "-h"], capture_output=True, text=True, timeout=60)
    return ros2 if r.returncode == 0 else None


def test_ros2_launch_runs_the_demo_on_loopback_and_ends_with_the_simulator(on_ament_path, tmp_path):
    """The real `ros2 launch nav_correction demo.launch.py` (when a ros2 with launch_ros is found),
    in a fresh network namespace (navros.hermetic), with demo.yaml cut to 40 s of flight (2 s wall)."""
    ros2 = _ros2_launch()
    if ros2 is None:
        pytest.skip("no `ros2 launch` (ros2launch, launch, launch_ros and composition_interfaces: none on PyPI)")
    demo = (on_ament_path / "share" / PKG / "config" / "demo.yaml").read_text()
    assert "    rate_factor: 20.0\n" in demo
    short = tmp_path / "short_demo.yaml"
    short.write_text(demo.replace("    rate_factor: 20.0\n", "    rate_factor: 20.0\n    duration_s: 40.0\n"))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "scripts"), os.environ.get("PYTHONPATH", "")]))
    env.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
    r = subprocess.run([sys.executable, "-m", "navros.hermetic", "--", ros2, "launch", PKG, "demo.launch.py",
                        f"params:={short}"], env=env, capture_output=True, text=True, timeout=120)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-3000:]
    assert re.search(r"\[platform_sim-\d+\] .*discovery Localhost", out), out[-3000:]
    assert re.search(r"\[nav_correction_node-\d+\] .*discovery Localhost", out), out[-3000:]
    assert re.search(r"platform_sim\]: done at 40\.0 s sim", out), out[-3000:]
    assert re.search(r"process\[platform_sim-\d+\] was required: shutting down launched system", out), out[-3000:]
    accepted = re.search(r"nav_correction_node\]: shutting down: (\d+) inputs accepted", out)
    assert accepted and int(accepted.group(1)) > 0, out[-3000:]
    print(f"ros2 launch: {accepted.group(0)}", file=sys.stderr)


def _colcon() -> str | None:
    return os.environ.get("NAVC_COLCON") or shutil.which("colcon")


@pytest.mark.skipif(_colcon() is None, reason="no `colcon` (PyPI colcon-core + colcon-ros + colcon-cmake; "
                                                "set NAVC_COLCON or put one on PATH)")
def test_colcon_build_of_scripts_ament_installs_what_the_script_installs(prefix, tmp_path):
    """scripts/ament as a colcon ament_cmake package, against this venv's ament_cmake (the
    binaries taken from NAVC_BIN_DIR, no cargo): the script's files of nav_correction, byte for
    byte, plus the hooks and CMake config that ament_package() and colcon add."""
    venv = Path(sys.prefix)
    if not (venv / "share" / "ament_cmake").is_dir() or not (venv / "bin" / "cmake").exists():
        pytest.skip(f"{venv} has no ament_cmake / cmake (scripts/jazzy_env.sh)")
    env = dict(os.environ, AMENT_PREFIX_PATH=str(venv), CMAKE_PREFIX_PATH=str(venv),
               PATH=f"{venv}/bin{os.pathsep}{os.environ['PATH']}")
    cmd = [_colcon(), "--log-base", str(tmp_path / "log"), "build", "--merge-install",
           "--build-base", str(tmp_path / "build"), "--install-base", str(tmp_path / "install"),
           "--base-paths", str(ROOT / "scripts" / "ament"), "--cmake-args", f"-DPython3_EXECUTABLE={sys.executable}",
           "-DBUILD_TESTING=OFF", f"-DNAVC_BIN_DIR={_bin_dir()}"]
    r = subprocess.run(cmd, env=env, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    ws = tmp_path / "install"

    def files(p):
        return {str(f.relative_to(p)) for f in p.rglob("*") if f.is_file() and "nav_correction_msgs" not in str(f)
                and (f.relative_to(p).parts[:2] in (("lib", PKG), ("share", PKG))
                     or f.relative_to(p).parts[:3] == ("share", "ament_index", "resource_index"))}

    mine, theirs = files(prefix), files(ws)
    assert mine <= theirs, f"missing from the colcon install: {sorted(mine - theirs)}"
    added = (f"share/{PKG}/cmake/", f"share/{PKG}/environment/", f"share/{PKG}/hook/", f"share/{PKG}/local_setup.",
             f"share/{PKG}/package.", "share/ament_index/resource_index/")
    assert all(f.startswith(added) for f in theirs - mine), sorted(theirs - mine)
    for f in mine:
        assert filecmp.cmp(ws / f, prefix / f, shallow=False), f
        assert os.access(ws / f, os.X_OK) == os.access(prefix / f, os.X_OK), f
