#!/usr/bin/env bash
# The main job, set-up included: the simulated robot walking under a scripted command
# sequence through the whole node graph (lockstep, headless), recorded and reported.
# ./scripts/demo.sh [walk_demo arguments]   (see docs/demo.md; --help lists them)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-7}"
exec walk_demo "$@"
