#!/usr/bin/env bash
# Set up (scripts/setup.sh) and run the whole test suite (CI's first step). Arguments go
# to pytest: for development, the fast tier, `bash scripts/test.sh -m "not slow"`
# (under a minute on 2 cores), or one folder, `bash scripts/test.sh tests/io`.
set -euo pipefail
cd "$(dirname "$0")/.."
# The optional extras are installed for the tests, so their tests run (never skip).
RIG_EXTRAS=test,mjx,nwb,sysid,sweep bash scripts/setup.sh
export MUJOCO_GL="${MUJOCO_GL:-osmesa}"
exec .venv/bin/python -m pytest "$@"
