# Source this (after scripts/setup.sh) to get the venv, the workspace overlay and a
# loopback-only ROS environment:  source scripts/env.sh
_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export VIRTUAL_ENV="$_ROOT/.venv"
export PATH="$VIRTUAL_ENV/bin:$_ROOT/install/humanoid_common/lib/humanoid_common:$PATH"
# The ROS wheels do not set AMENT_PREFIX_PATH; the venv is the underlay.
export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
# shellcheck disable=SC1091
[ -f "$_ROOT/install/setup.bash" ] && source "$_ROOT/install/setup.bash"
# Keep DDS discovery on loopback; every demo and test picks its own domain.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
export PYTHONUNBUFFERED=1
unset _ROOT
