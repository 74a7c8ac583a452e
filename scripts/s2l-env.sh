# Source this file to get the shake2learn environment in your shell:
#     source scripts/s2l-env.sh
# It activates .venv, brings in ROS 2 (apt's /opt/ros/jazzy or the PyPI wheels in .venv) and the
# built workspace (ros2_ws/install), and puts every package's executables (lib/<pkg>/) on PATH,
# so `s2l-sim`, `s2l-demo`, ... run directly. Build first with `make build`.
_s2l_root=$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")/.." && pwd)
_s2l_venv=${VENV:-$_s2l_root/.venv}
case "$_s2l_venv" in /*) ;; *) _s2l_venv=$_s2l_root/$_s2l_venv ;; esac
if [ -f /opt/ros/jazzy/setup.bash ]; then
  # shellcheck disable=SC1091
  source /opt/ros/jazzy/setup.bash
fi
# shellcheck disable=SC1091
source "$_s2l_venv/bin/activate"
if [ ! -f /opt/ros/jazzy/setup.bash ]; then
  # The wheels install the ROS prefix into the venv itself.
  export AMENT_PREFIX_PATH="$_s2l_venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  export CMAKE_PREFIX_PATH="$_s2l_venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
fi
if [ -f "$_s2l_root/ros2_ws/install/setup.bash" ]; then
  # colcon's setup.bash refers to unset variables; don't let a caller's `set -u` trip on them.
  _s2l_had_u=0; case $- in *u*) _s2l_had_u=1; set +u ;; esac
  # shellcheck disable=SC1091
  COLCON_CURRENT_PREFIX="$_s2l_root/ros2_ws/install" source "$_s2l_root/ros2_ws/install/setup.bash"
  [ "$_s2l_had_u" = 1 ] && set -u
  for _s2l_bin in "$_s2l_root"/ros2_ws/install/*/lib/s2l_*; do
    [ -d "$_s2l_bin" ] && PATH="$_s2l_bin:$PATH"
  done
  export PATH
fi
export S2L_ROOT="$_s2l_root"
# Single-threaded BLAS: the readout's small matrices gain nothing from threads, and threaded
# OpenBLAS on 2 shared cores was seen to stall ~100 ms in a 76x97 pinv. Override if you need to.
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"
unset _s2l_root _s2l_venv _s2l_bin _s2l_had_u
