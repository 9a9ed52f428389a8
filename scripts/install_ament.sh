#!/usr/bin/env bash
# Install nav_correction as a ROS 2 (ament) package into PREFIX, so that with PREFIX on
# AMENT_PREFIX_PATH `ros2 run nav_correction nav_correction_node`, `ros2 pkg prefix nav_correction`
# and `ros2 launch nav_correction demo.launch.py` find it (docs/ros.md, "Installing as a ROS 2 package").
#
# Usage: scripts/install_ament.sh [--bin-dir DIR] [--build-msgs] [--no-msgs] PREFIX
#   PREFIX        an ament prefix: absent, empty, or one that already holds an ament index
#                 (e.g. a colcon workspace's install/, or the ROS 2 Jazzy venv of scripts/jazzy_env.sh)
#   --bin-dir DIR take nav_correction_node, platform_sim and navc from DIR (no build); default:
#                 target/release, built first (`cargo build --release --bins`) when a binary is
#                 missing or older than the sources
#   --build-msgs  build nav_correction_msgs with rosidl even when the venv holds a current build
#   --no-msgs     leave nav_correction_msgs out (the nodes do not need it; rclpy peers do)
# Env:   NAVC_JAZZY_VENV   the ROS 2 Jazzy venv whose rosidl builds nav_correction_msgs (default
#                          target/jazzy-venv; made by scripts/jazzy_env.sh when it does not exist;
#                          an existing venv is only read)
#        NAVC_AMENT_BUILD  the build folder of nav_correction_msgs (default target/ament-build)
#
# What goes into PREFIX:
#   lib/nav_correction/{nav_correction_node,platform_sim,navc}    what `ros2 run` looks for
#   share/nav_correction/package.xml                              scripts/ament/package.xml
#   share/nav_correction/config/**.yaml                           the repo's config/ (not config/launch/)
#   share/nav_correction/launch/demo.launch.py                    scripts/ament/demo.launch.py
#   share/ament_index/resource_index/packages/nav_correction      the ament index marker
#   nav_correction_msgs: include/, lib/lib*.so, lib/python3.11/site-packages/, share/nav_correction_msgs/
#   (msg/, cmake/, environment hooks, local_setup.*) and its ament index resources (packages,
#   rosidl_interfaces, package_run_dependencies, parent_prefix_path) — the venv's own rosidl build
#   when it matches msg/, else built here with the venv's rosidl (cmake) into PREFIX.
# nav_correction needs no environment hooks: its executables are self-contained (no shared
# libraries or Python of its own in PREFIX), so AMENT_PREFIX_PATH is all `ros2 run` needs.
# Idempotent: what an earlier run installed of these two packages is removed first.
set -euo pipefail
caller=$PWD   # PREFIX and --bin-dir are relative to where the script was called from
cd "$(dirname "$0")/.."
root=$PWD
die() { echo "install_ament.sh: $*" >&2; exit 2; }
log() { echo "install_ament.sh: $*" >&2; }

bin_dir="" build_msgs=0 msgs=1 prefix=""
while [ $# -gt 0 ]; do
  case "$1" in
    --bin-dir) [ $# -ge 2 ] || die "--bin-dir needs a folder"; bin_dir=$2; shift 2 ;;
    --build-msgs) build_msgs=1; shift ;;
    --no-msgs) msgs=0; shift ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) die "unknown option $1 (see --help)" ;;
    *) [ -z "$prefix" ] || die "one PREFIX only (got '$prefix' and '$1')"; prefix=$1; shift ;;
  esac
done

venv=${NAVC_JAZZY_VENV:-$root/target/jazzy-venv}
case "$venv" in /*) ;; *) venv=$root/$venv ;; esac
build_root=${NAVC_AMENT_BUILD:-$root/target/ament-build}
case "$build_root" in /*) ;; *) build_root=$root/$build_root ;; esac
if [ "$msgs" = 1 ] && [ ! -x "$venv/bin/python" ] && [ -n "${ROS_DISTRO:-}" ]; then
  # a sourced ROS 2 has its own Python: a venv build (CPython 3.11, PyPI wheels) would not import there
  die "ROS 2 $ROS_DISTRO is sourced and there is no venv at $venv: nav_correction_msgs" \
    "from a venv would be built for the venv's CPython 3.11, not this ROS 2; install with --no-msgs and build" \
    "nav_correction_msgs with colcon (scripts/make_msg_package.sh; docs/ros.md), or make the venv first (scripts/jazzy_env.sh)"
fi

# --- PREFIX ------------------------------------------------------------------------------------
[ -n "$prefix" ] || die "usage: scripts/install_ament.sh [--bin-dir DIR] [--build-msgs] [--no-msgs] PREFIX"
case "$prefix" in *:*) die "PREFIX '$prefix' has a ':' (it could not be an entry of AMENT_PREFIX_PATH)" ;; esac
prefix=$(cd "$caller" && realpath -m -- "$prefix")
[ "$prefix" != / ] || die "PREFIX is /: give a folder of its own (e.g. ~/nav_ws/install)"
[ "$prefix" != "$root" ] || die "PREFIX is the repository itself: give a folder of its own (e.g. target/ament)"
if [ -e "$prefix" ] && [ ! -d "$prefix" ]; then
  die "PREFIX $prefix exists and is not a folder"
fi
if [ -d "$prefix" ] && [ -n "$(ls -A "$prefix")" ] && [ ! -d "$prefix/share/ament_index/resource_index" ]; then
  die "PREFIX $prefix is not empty and holds no ament index (share/ament_index/resource_index): refusing to install into it"
fi
mkdir -p "$prefix" 2>/dev/null || die "cannot create PREFIX $prefix"
[ -w "$prefix" ] || die "PREFIX $prefix is not writable"

# --- the binaries ------------------------------------------------------------------------------
bins=(nav_correction_node platform_sim navc)
if [ -n "$bin_dir" ]; then
  bin_dir=$(cd "$caller" && realpath -m -- "$bin_dir")
else
  bin_dir=$root/target/release
  need_build=0
  for b in "${bins[@]}"; do
    if [ ! -x "$bin_dir/$b" ] || [ -n "$(find src msg Cargo.toml Cargo.lock -newer "$bin_dir/$b" -print -quit)" ]; then
      need_build=1
    fi
  done
  if [ "$need_build" = 1 ]; then
    command -v cargo >/dev/null || die "cargo not found: install Rust (rustup) first"
    log "cargo build --release --bins (a cold build takes a few minutes)"
    cargo build --release --bins >&2
  fi
fi
for b in "${bins[@]}"; do
  [ -x "$bin_dir/$b" ] || die "$bin_dir/$b is missing or not executable"
done

# --- nav_correction_msgs: the venv's build, or one made here -------------------------------------

# the files of nav_correction_msgs in a prefix (relative), as its ament_cmake install lays them out
msgs_files() {
  local p=$1
  (cd "$p" && for f in include/nav_correction_msgs share/nav_correction_msgs lib/libnav_correction_msgs__*.so \
      lib/python3*/site-packages/nav_correction_msgs lib/python3*/site-packages/nav_correction_msgs-*.egg-info \
      share/ament_index/resource_index/*/nav_correction_msgs; do
    [ -e "$f" ] && echo "$f"
  done; true)
}

# the venv's installed nav_correction_msgs is current: the same .msg files as msg/, and its Python package there
venv_msgs_current() {
  local d=$venv/share/nav_correction_msgs/msg
  [ -d "$d" ] && [ -n "$(ls "$venv"/lib/python3*/site-packages/nav_correction_msgs/__init__.py 2>/dev/null)" ] || return 1
  [ "$(cd msg && ls ./*.msg | sort)" = "$(cd "$d" && ls ./*.msg | sort)" ] || return 1
  local m
  for m in msg/*.msg; do cmp -s "$m" "$d/$(basename "$m")" || return 1; done
}

install_msgs_from_venv() {
  log "nav_correction_msgs: copying the venv's rosidl build ($venv)"
  local f
  while IFS= read -r f; do
    mkdir -p "$prefix/$(dirname "$f")"
    cp -a "$venv/$f" "$prefix/$(dirname "$f")/"
  done < <(msgs_files "$venv")
  # the one file that names its install prefix (the fallback of AMENT_CURRENT_PREFIX)
  sed -i "s|^: \${AMENT_CURRENT_PREFIX:=\"$venv\"}|: \${AMENT_CURRENT_PREFIX:=\"$prefix\"}|" \
    "$prefix/share/nav_correction_msgs/local_setup.sh"
}

# rosidl from the venv, as scripts/jazzy_env.sh builds it, but installed into PREFIX. The build
# folder is kept (keyed by the inputs): another PREFIX only reconfigures and installs (~3 s).
install_msgs_built() {
  local want build py=$venv/bin/python
  [ -x "$venv/bin/cmake" ] && [ -d "$venv/share/rosidl_default_generators" ] \
    || die "the venv $venv has no rosidl/cmake to build nav_correction_msgs (make it with scripts/jazzy_env.sh)"
  want=$(sha256sum msg/*.msg msg/package/* scripts/make_msg_package.sh scripts/cmake/rosidl_wheel_fixup.cmake \
         | sha256sum | cut -c1-16)
  build=$build_root/nav_correction_msgs-$want
  log "nav_correction_msgs: building with rosidl from $venv in $build"
  if [ ! -f "$build/CMakeCache.txt" ]; then
    rm -rf "$build"
    mkdir -p "$build"
    scripts/make_msg_package.sh "$build/src" >/dev/null
  fi
  (
    # the flags and why: scripts/jazzy_env.sh
    export AMENT_PREFIX_PATH=$venv CMAKE_PREFIX_PATH=$venv
    cd "$build"
    "$venv/bin/cmake" "$build/src/nav_correction_msgs" -DCMAKE_INSTALL_PREFIX="$prefix" -DPython3_EXECUTABLE="$py" \
      -DBUILD_TESTING=OFF -DCMAKE_PROJECT_INCLUDE="$root/scripts/cmake/rosidl_wheel_fixup.cmake" >cmake.log 2>&1 \
      || { tail -40 cmake.log >&2; die "configure of nav_correction_msgs failed (log: $build/cmake.log)"; }
    make -j"$(nproc)" >make.log 2>&1 && make install >>make.log 2>&1 \
      || { tail -40 make.log >&2; die "build of nav_correction_msgs failed (log: $build/make.log)"; }
  )
}

if [ "$msgs" = 1 ] && [ ! -x "$venv/bin/python" ]; then
  log "no venv at $venv: making it with scripts/jazzy_env.sh"
  NAVC_JAZZY_VENV=$venv scripts/jazzy_env.sh >/dev/null
fi

# --- install -----------------------------------------------------------------------------------
t0=$(date +%s.%N)
share=$prefix/share/nav_correction
rm -rf "$prefix/lib/nav_correction" "$share"
mkdir -p "$prefix/lib/nav_correction" "$share/config" "$share/launch" "$prefix/share/ament_index/resource_index/packages"
for b in "${bins[@]}"; do
  install -m 0755 "$bin_dir/$b" "$prefix/lib/nav_correction/$b"
done
install -m 0644 scripts/ament/package.xml "$share/package.xml"
install -m 0644 scripts/ament/demo.launch.py "$share/launch/demo.launch.py"
(cd config && find . -path ./launch -prune -o -name '*.yaml' -print) | while IFS= read -r f; do
  install -D -m 0644 "config/$f" "$share/config/$f"
done
: > "$prefix/share/ament_index/resource_index/packages/nav_correction"

if [ "$msgs" = 1 ]; then
  if [ "$(realpath "$venv")" = "$prefix" ] && [ "$build_msgs" = 0 ] && venv_msgs_current; then
    log "nav_correction_msgs: already current in $prefix (the venv itself)"
  else
    while IFS= read -r f; do rm -rf "${prefix:?}/$f"; done < <(msgs_files "$prefix")
    if [ "$build_msgs" = 0 ] && venv_msgs_current; then
      install_msgs_from_venv
    else
      install_msgs_built
    fi
  fi
  pyver=$("$venv/bin/python" -c 'import sys; print("%d.%d" % sys.version_info[:2])')
  # the check a user relies on: the message package imports from PREFIX alone
  PYTHONPATH=$prefix/lib/python$pyver/site-packages LD_LIBRARY_PATH=$prefix/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH} \
    "$venv/bin/python" -c 'import nav_correction_msgs.msg as m, sys; sys.exit(0 if m.InsSolution.__module__.startswith("nav_correction_msgs") and m.__file__.startswith(sys.argv[1]) else 1)' "$prefix" \
    || die "nav_correction_msgs was installed into $prefix but does not import from there"
fi

# --- what was installed, and how to use it -------------------------------------------------------
took=$(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }')
echo "installed into $prefix in $took s:"
for b in "${bins[@]}"; do echo "  lib/nav_correction/$b"; done
echo "  share/nav_correction/package.xml"
echo "  share/nav_correction/launch/demo.launch.py"
echo "  share/nav_correction/config/: $(cd "$share/config" && find . -name '*.yaml' | wc -l) parameter/scenario files"
echo "  share/ament_index/resource_index/packages/nav_correction"
if [ "$msgs" = 1 ]; then
  echo "  nav_correction_msgs: $(cd "$prefix" && msgs_files . | xargs -I{} find {} -type f | wc -l) files (include/, lib/, lib/python$pyver/site-packages/, share/nav_correction_msgs/, the ament index)"
fi
cat <<EOF

Use it (in a ROS 2 Jazzy shell, or the venv of scripts/jazzy_env.sh for Python peers):
  export AMENT_PREFIX_PATH=$prefix\${AMENT_PREFIX_PATH:+:\$AMENT_PREFIX_PATH}
  ros2 pkg prefix nav_correction
  ros2 run nav_correction nav_correction_node --ros-args --params-file $share/config/nav_correction_node.yaml
  ros2 run nav_correction platform_sim --ros-args -p scenario:=manoeuvres -p rate_factor:=20
  ros2 launch nav_correction demo.launch.py
EOF
if [ "$msgs" = 1 ]; then
  cat <<EOF
rclpy peers need nav_correction_msgs (built for $venv/bin/python, Python $pyver):
  export PYTHONPATH=$prefix/lib/python$pyver/site-packages\${PYTHONPATH:+:\$PYTHONPATH}
  export LD_LIBRARY_PATH=$prefix/lib\${LD_LIBRARY_PATH:+:\$LD_LIBRARY_PATH}
  (or all three at once: . $prefix/share/nav_correction_msgs/local_setup.sh)
EOF
fi
