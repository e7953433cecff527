#!/usr/bin/env bash
# Set up (scripts/setup.sh) and run the whole test suite (CI's first step): the fast tier
# (`-m "not slow"`), then the slow tests, each timed, on pytest-xdist workers (-n auto,
# pyproject's addopts). Arguments go to pytest instead, in one run: for development, the
# fast tier, `bash scripts/test.sh -m "not slow"`, or one folder, `bash scripts/test.sh
# tests/io`; `-n 0` runs in one process (--pdb).
set -euo pipefail
cd "$(dirname "$0")/.."
# The optional extras are installed for the tests, so their tests run (never skip);
# docs too: tests/test_docstrings.py resolves references with Sphinx.
RIG_EXTRAS=test,mjx,nwb,sysid,sweep,docs bash scripts/setup.sh
export MUJOCO_GL="${MUJOCO_GL:-osmesa}"
# Python's bytecode cache on (a machine may set PYTHONDONTWRITEBYTECODE): the suite's
# processes (two xdist workers a tier, Dask workers, CLI subprocesses) each import rig and
# the tests again, and a collection compiles for 9 s without the cache, 3.6 s with it
unset PYTHONDONTWRITEBYTECODE
# One BLAS thread per process: the xdist workers already fill the cores (-n auto), and
# OpenBLAS's own threads on top of them cost a third more CPU in identify's SVDs
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}" OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}"
if [ "$#" -gt 0 ]; then
  exec .venv/bin/python -m pytest "$@"
fi
# Both tiers run even when the first fails; the first non-zero exit is the script's
# (pytest's 5, no test selected, included: neither tier may be empty).
t0=$EPOCHREALTIME
.venv/bin/python -m pytest -m "not slow" && fast=0 || fast=$?
t1=$EPOCHREALTIME
.venv/bin/python -m pytest -m slow && slow=0 || slow=$?
t2=$EPOCHREALTIME
awk -v a="$t0" -v b="$t1" -v c="$t2" -v f="$fast" -v s="$slow" 'BEGIN {
  printf "test: the fast tier (-m \"not slow\") %.0f s (exit %d), the slow tier (-m slow) %.0f s (exit %d), %.0f s in all\n", b - a, f, c - b, s, c - a }'
[ "$fast" = 0 ] || exit "$fast"
exit "$slow"
