#!/usr/bin/env bash
# The main job, set-up included: the simulated robot walking under commands through the
# whole node graph. ./scripts/demo.sh [launch_graph arguments]
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-7}"
exec launch_graph "$@"
