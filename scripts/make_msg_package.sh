#!/usr/bin/env bash
# Assemble the ROS 2 interface package nav_correction_msgs from msg/ into OUT (default ./ros_ws/src),
# ready for `colcon build` on a machine with ROS 2 Jazzy.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-ros_ws/src}
pkg="$out/nav_correction_msgs"
mkdir -p "$pkg/msg"
cp msg/package/package.xml msg/package/CMakeLists.txt "$pkg/"
cp msg/*.msg "$pkg/msg/"
echo "assembled $pkg (colcon build --packages-select nav_correction_msgs)"
