"""The command line: thin shells over library calls (``rvmon check``, ``run``, ``live``, ...)."""

from __future__ import annotations


def entry_point() -> None:
    """The ``rvmon`` console script: an interrupt while the command's modules load is a quiet exit 130."""
    import sys

    try:
        from rvmon.cli.commands import main
    except KeyboardInterrupt:
        sys.exit(130)
    sys.exit(main())


def __getattr__(name: str):
    if name == "main":
        from rvmon.cli.commands import main

        return main
    raise AttributeError(name)


__all__ = ["entry_point", "main"]
