"""The command line: thin shells over library calls (``rvmon check``, ``run``, ``live``, ...)."""

from __future__ import annotations


def entry_point() -> None:
    """The ``rvmon`` console script (and ``python -m rvmon``): an interrupt while the command's modules load
    is a quiet exit 130; a module the installation lacks is one line and exit 70, never a traceback."""
    import sys

    try:
        from rvmon.cli.commands import main
    except KeyboardInterrupt:
        sys.exit(130)
    except ImportError as error:  # a required dependency is missing: the installation is incomplete
        print(f"rvmon: internal error: {type(error).__name__}: {error} (the installation is incomplete)", file=sys.stderr)
        sys.exit(70)
    sys.exit(main())


def __getattr__(name: str):
    if name == "main":
        from rvmon.cli.commands import main

        return main
    raise AttributeError(name)


__all__ = ["entry_point", "main"]
