#!/usr/bin/env bash
# Set up (scripts/setup.sh) and run the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
# The optional extras are installed for the tests, so their tests run (never skip).
RIG_EXTRAS=test,mjx,nwb,sysid,sweep bash scripts/setup.sh
export MUJOCO_GL="${MUJOCO_GL:-osmesa}"
exec .venv/bin/python -m pytest "$@"
