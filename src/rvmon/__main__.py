from rvmon.cli import entry_point

entry_point()
