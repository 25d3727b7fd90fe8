#!/usr/bin/env bash
# Set-up on a fresh machine: .venv with the pinned dependencies, then a colcon build
# of the workspace into install/. Idempotent: a second run checks stamps and takes seconds.
# A failed step removes its stamp, so the next run redoes it instead of trusting it.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
VENV="$ROOT/.venv"
fail() { echo "setup: $1" >&2; echo "setup: what to do: $2" >&2; exit 1; }

# --- Python -------------------------------------------------------------------------
PYTHON="${PYTHON:-}"
if [ -z "$PYTHON" ]; then
  for candidate in python3.11 python3.12 python3; do
    if command -v "$candidate" >/dev/null 2>&1; then PYTHON="$candidate"; break; fi
  done
fi
[ -n "$PYTHON" ] || fail "no python3 found" "install CPython 3.11 (or 3.12) with venv and pip, or set PYTHON=/path/to/python3.11"
PYVER="$("$PYTHON" -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null)" \
  || fail "$PYTHON does not run" "set PYTHON to a working CPython 3.11 interpreter"
case "$PYVER" in
  3.11|3.12) ;;
  *) fail "$PYTHON is Python $PYVER; the pinned wheels (torch 2.13.0 CPU, numpy 2.4.6) need 3.11 or 3.12" \
          "install Python 3.11 and run again, or set PYTHON=/path/to/python3.11" ;;
esac

# --- virtual environment --------------------------------------------------------------
REQ_HASH="$(cat requirements.txt constraints.txt | sha256sum | cut -c1-16)-$PYVER"
STAMP="$VENV/.setup-complete"
if [ ! -f "$STAMP" ] || [ "$(cat "$STAMP")" != "$REQ_HASH" ]; then
  echo "setup: creating $VENV with $PYTHON ($PYVER)"
  rm -rf "$VENV"
  "$PYTHON" -m venv "$VENV" || fail "could not create a virtual environment" "install the venv module (Debian: apt-get install python3-venv)"
  if ! "$VENV/bin/python" -m pip install --disable-pip-version-check -q -r requirements.txt -c constraints.txt; then
    rm -rf "$VENV"
    fail "package installation failed (see pip's message above)" "check the network to the package registry, then run this script again"
  fi
  echo "$REQ_HASH" > "$STAMP"
fi

# --- colcon build ----------------------------------------------------------------------
# Python sources are symlinked (--symlink-install), so only package metadata and config
# changes need a rebuild.
BUILD_HASH="$( (find src \( -name package.xml -o -name setup.py -o -name setup.cfg \) -print0 | sort -z | xargs -0 cat; find config src -type f -name '*.yaml' -o -name '*.xml' | sort) | sha256sum | cut -c1-16)"
BUILD_STAMP="$ROOT/install/.build-complete"
if [ ! -f "$BUILD_STAMP" ] || [ "$(cat "$BUILD_STAMP")" != "$BUILD_HASH" ]; then
  echo "setup: colcon build"
  rm -f "$BUILD_STAMP"
  export AMENT_PREFIX_PATH="$VENV"
  if ! "$VENV/bin/colcon" --log-base log build --base-paths src --symlink-install \
        --event-handlers console_cohesion- summary+ >log_build.txt 2>&1; then
    cat log_build.txt >&2
    fail "colcon build failed (output above, also in log_build.txt)" "fix the package named in the error and run again"
  fi
  rm -f log_build.txt
  echo "$BUILD_HASH" > "$BUILD_STAMP"
fi
echo "setup: ready (venv: $VENV, workspace: $ROOT/install)"
