# Source this (after scripts/setup.sh) to get the venv, the workspace overlay and a
# loopback-only ROS environment:  source scripts/env.sh
_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export VIRTUAL_ENV="$_ROOT/.venv"
export PATH="$VIRTUAL_ENV/bin:$_ROOT/install/humanoid_common/lib/humanoid_common:$PATH"
# The ROS wheels do not set AMENT_PREFIX_PATH; the venv is the underlay.
export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
# colcon's setup.bash reads unset variables (COLCON_TRACE): source it without `set -u`,
# then restore the caller's setting.
case $- in *u*) _HAD_U=1; set +u ;; *) _HAD_U=0 ;; esac
# shellcheck disable=SC1091
if [ -f "$_ROOT/install/setup.bash" ]; then source "$_ROOT/install/setup.bash"; fi
[ "$_HAD_U" = 1 ] && set -u
unset _HAD_U
# Keep DDS discovery on loopback; every demo and test picks its own domain.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
# The graph's DDS transport (UDP on 127.0.0.1, no shared memory) for this shell's tools too;
# launch_graph sets it for its nodes from the graph file (config/graph.yaml, dds_profile).
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$_ROOT/config/fastdds_loopback.xml}"
export PYTHONUNBUFFERED=1
unset _ROOT
