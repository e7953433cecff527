"""The rig's version, from one source: the installed package's metadata (pyproject.toml)."""

from importlib import metadata

try:
    __version__ = metadata.version("virtual-muscle-rig")
except metadata.PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"

__all__ = ["__version__"]
