"""The virtual muscle rig (see README.md)."""

__version__ = "0.1.0"
