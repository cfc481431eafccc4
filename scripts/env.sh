# Source me: `. scripts/env.sh` puts the venv, the ROS wheels and the built workspace on the paths,
# and keeps DDS on this machine (loopback only) with a domain id of its own.
#   --no-workspace   do not source install/setup.bash (used while building it)
_rgbsq_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export VIRTUAL_ENV="$_rgbsq_root/.venv"
case ":$PATH:" in *":$VIRTUAL_ENV/bin:"*) ;; *) export PATH="$VIRTUAL_ENV/bin:$PATH" ;; esac
# The PyPI wheels do not set these; ament_index and CMake need them to find the wheels' packages.
export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$VIRTUAL_ENV"
export CMAKE_PREFIX_PATH="${CMAKE_PREFIX_PATH:+$CMAKE_PREFIX_PATH:}$VIRTUAL_ENV"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# DDS must stay on loopback: never multicast on the network.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# Camera images through shared memory whole, not in 64 KiB fragments that best effort drops
# (why, and the measured loss: src/rgbsq/graph/fastdds_localhost.xml). Yours wins if set.
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$_rgbsq_root/src/rgbsq/graph/fastdds_localhost.xml}"
# scipy least_squares SVDs are ~300x slower with multi-threaded OpenBLAS on a busy 2-core machine
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"
unset ROS_LOCALHOST_ONLY
# A domain id of our own unless the caller chose one (tests pick theirs per test).
if [ -z "${ROS_DOMAIN_ID:-}" ]; then
  ROS_DOMAIN_ID="$(( ($$ % 90) + 5 ))"
  export ROS_DOMAIN_ID
fi
if [ "${1:-}" != "--no-workspace" ] && [ -f "$_rgbsq_root/install/setup.bash" ]; then
  # shellcheck disable=SC1091
  . "$_rgbsq_root/install/setup.bash"
fi
unset _rgbsq_root
