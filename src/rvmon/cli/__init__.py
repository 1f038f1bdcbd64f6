"""The command line: thin shells over library calls (``rvmon check``, ``run``, ``live``, ...)."""

from rvmon.cli.commands import entry_point, main

__all__ = ["entry_point", "main"]
