#!/usr/bin/env bash
# Install ROS 1 from Debian's packages (bookworm) if anything is missing.
# Idempotent: does nothing but check when all packages are present.
# Usage: scripts/setup_ros.sh [--screenshots]   (--screenshots adds rviz, xvfb, imagemagick)
set -euo pipefail

PACKAGES=(
  ros-core catkin ros-message-generation rosbash rospack-tools
  python3-rospy python3-std-msgs python3-geometry-msgs python3-nav-msgs
  python3-sensor-msgs python3-visualization-msgs
  ros-std-msgs ros-geometry-msgs ros-nav-msgs ros-sensor-msgs ros-visualization-msgs
  libstd-msgs-dev libgeometry-msgs-dev libnav-msgs-dev libsensor-msgs-dev libvisualization-msgs-dev
  python3-venv make g++
  python3-actionlib python3-move-base-msgs ros-move-base-msgs libmove-base-msgs-dev
  ros-actionlib-msgs libactionlib-msgs-dev python3-actionlib-msgs
  python3-tf2-ros python3-tf python3-rostest python3-interactive-markers
)
if [[ "${1:-}" == "--screenshots" ]]; then
  PACKAGES+=(rviz xvfb xauth imagemagick)
fi

missing=()
for pkg in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$pkg")
  fi
done

if [[ ${#missing[@]} -eq 0 ]]; then
  echo "setup_ros: all ${#PACKAGES[@]} ROS packages are installed"
  exit 0
fi

echo "setup_ros: missing packages: ${missing[*]}"
if [[ "$(id -u)" -ne 0 ]]; then
  echo "setup_ros: error: not root; install them with:" >&2
  echo "  sudo apt-get install -y --no-install-recommends ${missing[*]}" >&2
  exit 1
fi

echo "setup_ros: apt-get update"
apt-get update
echo "setup_ros: apt-get install ${missing[*]}"
DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends "${missing[@]}"
echo "setup_ros: done"
