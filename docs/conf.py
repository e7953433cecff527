"""Sphinx configuration of the rig's documentation (built by ``bash scripts/docs.sh``).

Markdown pages are MyST, docstrings numpydoc, the gallery sphinx-gallery
(examples under ``docs/examples`` run at build time). The measured tables are
rendered from ``docs/data/*.json`` by ``docs/_ext/rig_docs.py``; no table of
measured numbers is typed into a page.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(DOCS / "_ext"))
sys.path.insert(0, str(ROOT))

# The gallery's video example needs an offscreen OpenGL backend; MuJoCo reads
# MUJOCO_GL once, at its first import, so it is set before anything imports it.
# scripts/docs.sh sets it too; this line covers a bare sphinx-build.
os.environ.setdefault("MUJOCO_GL", "osmesa")

import rig  # noqa: E402  (after sys.path)

project = "Virtual Muscle Rig"
author = "the rig's maintainers"
copyright = "2026, " + author
release = rig.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "rig_docs",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "examples/GALLERY_HEADER.rst", "**.ipynb_checkpoints"]
templates_path = ["_templates"]

# MyST: $...$ maths, ::: fences, and heading anchors for links between pages.
myst_enable_extensions = ["dollarmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# autodoc / autosummary / numpydoc: the public API only (docs/api.md lists it).
autosummary_generate = True
autodoc_default_options = {"members": False}
autodoc_typehints = "none"          # numpydoc's Parameters section says the types
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# A reference that resolves to nothing fails the -W build, so a renamed or removed
# module (rig.io.lab_nwb once rendered silently) cannot linger in a page or docstring.
# Ignored: third-party names only, which these docs do not link (no intersphinx).
nitpicky = True
nitpick_ignore_regex = [
    (r"py:.*", r"(numpy|np|scipy|pandas|pd|matplotlib|mujoco|jax|dask|distributed|xarray)(\..*)?"),
]

sphinx_gallery_conf = {
    "examples_dirs": "examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",      # every plot_*.py runs at build time
    "download_all_examples": False,
    "remove_config_comments": True,
    "matplotlib_animations": False,
    "within_subsection_order": "FileNameSortKey",
}

html_theme = "alabaster"
# docs/_static/twitch.png (scripts/docs.sh draws it) is an image of index.md, copied
# like any other; no static path is needed, so a bare sphinx-build only misses the image.
html_title = f"Virtual Muscle Rig {release}"
html_theme_options = {
    "description": "Bawa, Mannard & Stein (1976) as a MuJoCo model",
    "fixed_sidebar": True,
    "page_width": "1100px",
    "sidebar_width": "230px",
}
