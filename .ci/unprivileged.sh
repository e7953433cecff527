#!/usr/bin/env bash
# Run pytest as an unprivileged user against this checkout's .venv (called by .ci/run).
#
# CI runs as root, and root may write into a read-only folder, so the checks that
# an unwritable --out is refused skip there ("running as root"). This runs the
# given tests as the user RIG_CI_USER (default rig-ci, created once with useradd)
# and fails unless every one of them passed: none may skip.
#
#   bash .ci/unprivileged.sh tests/cli/test_cli.py::test_unwritable_out_leaves_no_file ...
#
# Each argument names one test (no parametrised families): the count of passes is checked.
#
# The user needs to reach the checkout and the interpreter behind .venv/bin/python
# (pyenv keeps it under /root, mode 700): a folder on either path that others cannot
# enter gets o+x (enter, not list) for the run and is restored on exit. The user
# writes only into a temporary folder of its own (HOME, TMPDIR, pytest's basetemp).
set -euo pipefail
cd "$(dirname "$0")/.."
[ "$#" -gt 0 ] || { echo "unprivileged: name the tests to run" >&2; exit 2; }
[ "$(id -u)" = 0 ] || { echo "unprivileged: must start as root (runs the tests as another user)" >&2; exit 2; }

user=${RIG_CI_USER:-rig-ci}
if ! id -u "$user" >/dev/null 2>&1; then
  # exit 9: created meanwhile by a concurrent run
  useradd --system --no-create-home --shell /usr/sbin/nologin "$user" || [ "$?" = 9 ]
fi

opened=()
work=""
cleanup() {
  local d
  for d in "${opened[@]}"; do chmod o-x "$d"; done
  if [ -n "$work" ]; then rm -rf "$work"; fi
}
trap cleanup EXIT

# Folders from / down to $1 that others cannot enter: open them for this run.
open_path() {
  local d=$1 dirs=()
  while [ "$d" != / ]; do dirs=("$d" "${dirs[@]}"); d=$(dirname "$d"); done
  for d in "${dirs[@]}"; do              # top down: a folder is tested once its parent opens
    if [ -d "$d" ] && ! runuser -u "$user" -- test -x "$d"; then
      echo "unprivileged: o+x on $d for this run (restored on exit)"
      chmod o+x "$d"
      opened+=("$d")
    fi
  done
}
open_path "$PWD"
open_path "$(dirname "$(readlink -f .venv/bin/python)")"

work=$(mktemp -d "${TMPDIR:-/tmp}/rig-unprivileged.XXXXXX")
chown "$user" "$work"
chmod 700 "$work"

runuser -u "$user" -- .venv/bin/python -c "import rig, mujoco" || {
  echo "unprivileged: $user cannot import rig from $PWD/.venv (is the checkout readable by others?)" >&2
  exit 1
}

log="$work/pytest.log"
set +e
runuser -u "$user" -- env HOME="$work" TMPDIR="$work" MPLCONFIGDIR="$work/mpl" \
  PYTHONDONTWRITEBYTECODE=1 MUJOCO_GL="${MUJOCO_GL:-osmesa}" \
  .venv/bin/python -m pytest -p no:cacheprovider --basetemp="$work/pytest" -rA "$@" >"$log" 2>&1
rc=$?
set -e
cat "$log"
if [ "$rc" != 0 ]; then
  echo "unprivileged: pytest as $user exited $rc" >&2
  exit 1
fi
passed=$(grep -c '^PASSED ' "$log" || true)
if [ "$passed" != "$#" ] || grep -q '^SKIPPED ' "$log"; then
  echo "unprivileged: $passed of $# tests passed as $user; every one must run and pass" >&2
  exit 1
fi
echo "unprivileged: $passed of $# passed as $user"
