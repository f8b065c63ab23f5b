"""``python -m erosion_cli``: the same command line as ``erosion``."""

from .cli.app import entry

entry()
