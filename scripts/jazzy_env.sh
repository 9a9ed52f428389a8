#!/usr/bin/env bash
# Real ROS 2 Jazzy for the test suite: a virtual environment with the PyPI wheels of rclpy (Fast
# DDS) and the standard messages (scripts/requirements-jazzy.txt) plus the harness's own
# requirements (scripts/requirements.txt), and nav_correction_msgs built from msg/ with the real
# rosidl generators of those wheels and installed into the venv's prefix, where rclpy finds it
# with no environment variables; beside it tf2_msgs (TFMessage, the /tf message: no wheel of it on
# PyPI) from msg/tf2_msgs/ and msg/standard/tf2_msgs/msg/, built the same way after it.
#
# Usage: scripts/jazzy_env.sh          progress on stderr; the venv's python on stdout (last line)
#        PY=$(scripts/jazzy_env.sh) && "$PY" -c 'from nav_correction_msgs.msg import InsSolution'
# Env:   NAVC_JAZZY_VENV    the venv (default: target/jazzy-venv)
#        NAVC_JAZZY_PYTHON  the interpreter that creates it (default: python3.11, else python3);
#                           must be CPython 3.11, the only Python the Jazzy wheels are built for
#
# Idempotent: a stamp in the venv holds a hash of everything the result depends on (msg/*.msg,
# msg/package/*, msg/tf2_msgs/*, the TFMessage definition, both requirement files, the CMake
# fix-up, make_msg_package.sh and this script);
# when it matches, nothing is done (well under a second).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD

venv=${NAVC_JAZZY_VENV:-$root/target/jazzy-venv}
case "$venv" in /*) ;; *) venv=$root/$venv ;; esac
build=$venv.msgs-build
tfbuild=$venv.tf2-msgs-build
stamp=$venv/.navc-jazzy-stamp
log() { echo "jazzy_env: $*" >&2; }

inputs=(scripts/requirements-jazzy.txt scripts/requirements.txt scripts/cmake/rosidl_wheel_fixup.cmake
        scripts/make_msg_package.sh scripts/jazzy_env.sh msg/package/* msg/*.msg
        msg/tf2_msgs/* msg/standard/tf2_msgs/msg/*.msg)
want=$(sha256sum "${inputs[@]}" | sha256sum | cut -d' ' -f1)

if [ -x "$venv/bin/python" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  log "up to date ($venv)"
  echo "$venv/bin/python"
  exit 0
fi

t_all=$(date +%s.%N)
since() { awk -v a="$1" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }'; }

# --- the venv --------------------------------------------------------------------------------
if [ ! -x "$venv/bin/python" ]; then
  base=${NAVC_JAZZY_PYTHON:-}
  if [ -z "$base" ]; then
    base=$(command -v python3.11 || command -v python3 || true)
  fi
  [ -n "$base" ] || { log "no python3.11 found (set NAVC_JAZZY_PYTHON)"; exit 1; }
  ver=$("$base" -c 'import sys; print("%d.%d" % sys.version_info[:2])')
  if [ "$ver" != "3.11" ]; then
    log "$base is Python $ver: the ROS 2 Jazzy wheels on PyPI are for CPython 3.11 only (set NAVC_JAZZY_PYTHON)"
    exit 1
  fi
  log "creating $venv with $base"
  mkdir -p "$(dirname "$venv")"
  "$base" -m venv "$venv"
fi
rm -f "$stamp"
py=$venv/bin/python

t=$(date +%s.%N)
log "pip install -r scripts/requirements-jazzy.txt -r scripts/requirements.txt"
"$py" -m pip install --quiet --disable-pip-version-check -r scripts/requirements-jazzy.txt -r scripts/requirements.txt >&2
log "wheels installed in $(since "$t") s"

# --- nav_correction_msgs and tf2_msgs with real rosidl ---------------------------------------
t=$(date +%s.%N)
# AMENT_PREFIX_PATH / CMAKE_PREFIX_PATH: the wheels install their ament index and CMake configs
# under the venv prefix, which nothing else points CMake at.
# -DPython3_EXECUTABLE: rosidl_generator_py must generate and link for the venv's interpreter.
# -DCMAKE_PROJECT_INCLUDE: the wheels' exported *__rosidl_generator_py targets carry include
# directories of the manylinux image that built them (/opt/python/cp311-cp311/...), which the
# generate step rejects as non-existent; the fix-up swaps them for this interpreter's (see there).
# -DBUILD_TESTING=OFF: no lint tests (their ament_lint packages are not installed).
# build_pkg NAME BUILD_DIR: configure, build and install BUILD_DIR/src/NAME into the venv.
build_pkg() {
  local name=$1 dir=$2
  (
    export AMENT_PREFIX_PATH=$venv CMAKE_PREFIX_PATH=$venv
    cd "$dir"
    "$venv/bin/cmake" "$dir/src/$name" -DCMAKE_INSTALL_PREFIX="$venv" -DPython3_EXECUTABLE="$py" \
      -DBUILD_TESTING=OFF -DCMAKE_PROJECT_INCLUDE="$root/scripts/cmake/rosidl_wheel_fixup.cmake" >cmake.log 2>&1 \
      || { tail -40 cmake.log >&2; log "configure of $name failed (log: $dir/cmake.log)"; exit 1; }
    make -j"$(nproc)" >make.log 2>&1 && make install >>make.log 2>&1 \
      || { tail -40 make.log >&2; log "build of $name failed (log: $dir/make.log)"; exit 1; }
  )
}
# what an earlier build installed goes first (a message removed from msg/ must not stay importable)
for b in "$build" "$tfbuild"; do
  if [ -f "$b/install_manifest.txt" ]; then
    while IFS= read -r f; do rm -f "$f"; done < "$b/install_manifest.txt"
  fi
  rm -rf "$b"
  mkdir -p "$b"
done
scripts/make_msg_package.sh "$build/src" >/dev/null
mkdir -p "$tfbuild/src/tf2_msgs/msg"
cp msg/tf2_msgs/package.xml msg/tf2_msgs/CMakeLists.txt "$tfbuild/src/tf2_msgs/"
cp msg/standard/tf2_msgs/msg/*.msg "$tfbuild/src/tf2_msgs/msg/"
# one after the other: side by side (each make -j$(nproc)) took longer on 2 cores than in turn
# (40 s against 21 + 7.5 s measured here, docs/testing.md)
build_pkg nav_correction_msgs "$build"
build_pkg tf2_msgs "$tfbuild"
# the check a test relies on: the generated packages import in the venv's python, nothing set
"$py" -c 'from nav_correction_msgs.msg import InsSolution, CorrectedNavigation; from tf2_msgs.msg import TFMessage; import rclpy' >&2 \
  || { log "nav_correction_msgs / tf2_msgs built but do not import"; exit 1; }
log "nav_correction_msgs and tf2_msgs built with rosidl and installed in $(since "$t") s"

echo "$want" > "$stamp"
log "ready in $(since "$t_all") s: $py"
echo "$py"
