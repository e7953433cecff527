#!/usr/bin/env bash
# The MuJoCo version matrix (issue 8): each supported MuJoCo version in a
# virtual environment of its own, `rig regress --quick --json` in each, and one
# table (Markdown and JSON): version x integrator -> worst engine-vs-map error,
# and whether the force traces of a fixed set of twitches are bit-identical
# across versions (scripts/engine_matrix_table.py holds the logic).
#
#   bash scripts/engine-matrix.sh [VERSION ...]
#
# Versions default to RIG_ENGINE_MATRIX_VERSIONS, else the list below (the
# oldest supported version first). Everything is written under
# ${RIG_ENGINE_MATRIX_DIR:-.engine-matrix} (venvs are reused on a second run):
#   venv-VERSION/          the environments (mujoco==VERSION numpy scipy matplotlib imageio)
#   results/VERSION/       regress.json, traces.npz, traces.json
#   engine-matrix.md/.json the table
# The checkout itself is not installed into the environments: they import it
# through PYTHONPATH, so nothing is written into the working tree but that folder.
set -euo pipefail
cd "$(dirname "$0")/.."
REPO=$(pwd)
PY=${PYTHON:-python3}
DIR=${RIG_ENGINE_MATRIX_DIR:-.engine-matrix}
DEFAULT_VERSIONS="3.3.4 3.7.0 3.17.0 4.0.0 4.0.1"
if [ "$#" -gt 0 ]; then VERSIONS="$*"; else VERSIONS=${RIG_ENGINE_MATRIX_VERSIONS:-$DEFAULT_VERSIONS}; fi
mkdir -p "$DIR/results"
DIR=$(cd "$DIR" && pwd)

status=0
table_py=""
for V in $VERSIONS; do
  venv="$DIR/venv-$V"
  if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c "import mujoco, sys; sys.exit(mujoco.__version__ != '$V')" 2>/dev/null; then
    echo "engine-matrix: creating $venv (mujoco==$V)" >&2
    rm -rf "$venv"
    "$PY" -m venv "$venv"
    "$venv/bin/python" -m pip install --quiet --upgrade pip
    if ! "$venv/bin/python" -m pip install --quiet "mujoco==$V" numpy scipy matplotlib 'imageio[ffmpeg]'; then
      echo "engine-matrix: mujoco==$V cannot be installed here; skipped" >&2
      rm -rf "$venv"; status=1; continue
    fi
  fi
  echo "engine-matrix: mujoco $V" >&2
  rm -rf "$DIR/results/$V"
  if ! PYTHONPATH="$REPO${PYTHONPATH:+:$PYTHONPATH}" MUJOCO_GL=${MUJOCO_GL:-osmesa} \
      "$venv/bin/python" "$REPO/scripts/engine_matrix_table.py" run --out "$DIR/results/$V"; then
    echo "engine-matrix: mujoco $V: the run failed" >&2
    status=1
  fi
  table_py="$venv/bin/python"   # any of the venvs has numpy for the table
done

[ -n "$table_py" ] || { echo "engine-matrix: no version could be installed" >&2; exit 1; }
"$table_py" "$REPO/scripts/engine_matrix_table.py" table --results "$DIR/results" --out "$DIR" || status=1
echo "engine-matrix: table in $DIR/engine-matrix.md and $DIR/engine-matrix.json" >&2
exit $status
