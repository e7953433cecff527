#!/usr/bin/env bash
# Set up the rig on a fresh Debian/Ubuntu machine with Python >= 3.11:
# OSMesa for headless rendering (apt-get, when missing) and a virtual
# environment in .venv with the package and the extras in RIG_EXTRAS
# (default: test; scripts/test.sh asks for test,mjx,nwb,sysid,sweep,docs). Versions are
# pinned by .ci/constraints.txt, the ones CI and the committed baseline use.
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PYTHON:-python3}
"$PY" - <<'PYEOF' || { echo "setup: Python >= 3.11 is required (found $("$PY" --version 2>&1))" >&2; exit 1; }
import sys
sys.exit(0 if sys.version_info >= (3, 11) else 1)
PYEOF

if ! ldconfig -p 2>/dev/null | grep -q 'libOSMesa\.so'; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "setup: installing libosmesa6 (offscreen OpenGL for rig render)"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libosmesa6 >/dev/null
  else
    echo "setup: libOSMesa not found; rendering needs it: sudo apt-get install -y libosmesa6" >&2
  fi
fi

if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
EXTRAS=${RIG_EXTRAS:-test}
.venv/bin/python -m pip install --quiet -c .ci/constraints.txt -e ".[$EXTRAS]"
echo "setup: done (.venv/bin/rig is the command; or: source .venv/bin/activate)"
