"""``python -m rig.cli``: the same as the ``rig`` command."""

from .app import console

console()
