#!/usr/bin/env bash
# The whole test suite, set-up included: ./scripts/test.sh [pytest arguments]
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
ruff check src test scripts
exec python -m pytest "$@"
