from rvmon.cli.commands import entry_point

entry_point()
