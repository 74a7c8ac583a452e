#!/usr/bin/env bash
# Build ros2_ws with colcon inside the s2l environment (called by `make build`).
set -euo pipefail
cd "$(dirname "$0")/.."
python_exe=$(command -v python)
echo "[s2l build] colcon build ($(cat .venv/.s2l-ros-mode 2>/dev/null || echo '?') ROS, $python_exe)"
# --symlink-install: edits to Python sources take effect without a rebuild.
# The venv prefix has no colcon local_setup files (the wheels are not a colcon install): skip that warning.
if ! colcon --log-base ros2_ws/log build \
    --base-paths ros2_ws/src --build-base ros2_ws/build --install-base ros2_ws/install \
    --symlink-install --event-handlers console_cohesion- summary+ \
    --cmake-args -DPython3_EXECUTABLE="$python_exe" -DBUILD_TESTING=OFF -Wno-dev 2>&1 \
    | { grep -v -e '^$' -e "doesn't contain any 'local_setup" || true; }; then
  echo "[s2l build] colcon build failed: see ros2_ws/log/latest_build/*/stdout_stderr.log" >&2
  exit 1
fi
