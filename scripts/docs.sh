#!/usr/bin/env bash
# Build the documentation (Sphinx: MyST pages, numpydoc docstrings, a gallery of
# examples run at build time) into docs/_build/html, with warnings as errors:
# a reference to a name that exists nowhere (nitpicky, docs/conf.py), a data file
# without its source or a failing example fails the build.
#
#   bash scripts/docs.sh [extra sphinx-build options]
#
# Installs the [docs] extra into .venv when it is missing (creating .venv with
# scripts/setup.sh first where there is none), pinned by .ci/constraints.txt.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ ! -x .venv/bin/python ]; then
  bash scripts/setup.sh
fi
if ! .venv/bin/python -c "import sphinx, numpydoc, myst_parser, sphinx_gallery" 2>/dev/null; then
  echo "docs: installing the [docs] extra into .venv"
  .venv/bin/python -m pip install --quiet -c .ci/constraints.txt -e '.[docs]'
fi

# MuJoCo reads MUJOCO_GL once, at its first import: set it before Sphinx (and
# the gallery's video example) start.
export MUJOCO_GL=osmesa

echo "docs: drawing docs/_static/twitch.png (scripts/readme_figure.py)"
.venv/bin/python scripts/readme_figure.py --out docs/_static/twitch.png

echo "docs: the README's Python example (python -m doctest README.md)"
.venv/bin/python -m doctest README.md

echo "docs: sphinx-build -W --keep-going -b html docs docs/_build/html"
start=$SECONDS
.venv/bin/python -m sphinx -W --keep-going -b html docs docs/_build/html "$@"
echo "docs: built in $((SECONDS - start)) s; open docs/_build/html/index.html"
