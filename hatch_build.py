"""Builds rvmon's runtime and its CPython binding (``src/rvmon/kernel/_binding.c`` with
``src/rvmon/kernel/runtime/rvmon_rt.c``) into the wheel as ``rvmon.kernel._kernel``.

The extension is optional at run time: rvmon has the same definitions in
Python (``rvmon.kernel``). So a machine without a C compiler still
installs rvmon, with a warning, and runs the reference path. Set
``RVMON_REQUIRE_NATIVE=1`` to make a failed compilation an error instead.

An editable install (``pip install -e .``) compiles the module in place,
beside its source, where the editable install imports it from.
"""

from __future__ import annotations

import os
import shlex
import subprocess
import sysconfig
import tempfile
from pathlib import Path

from hatchling.builders.hooks.plugin.interface import BuildHookInterface

SOURCES = (Path("src/rvmon/kernel/_binding.c"), Path("src/rvmon/kernel/runtime/rvmon_rt.c"))
#: -ffp-contract=off: no fused multiply-add, so the C arithmetic is bit for bit the Python reference's.
FLAGS = ["-O2", "-ffp-contract=off", "-fno-fast-math", "-fPIC", "-shared", "-std=c11", "-Wall"]


def compile_native(sources: tuple[Path, ...], target: Path) -> None:
    """Compile ``sources`` into the extension module ``target`` with ``$CC``, else the interpreter's own compiler."""
    compiler = shlex.split(os.environ.get("CC") or sysconfig.get_config_var("CC") or "cc")
    include = sysconfig.get_paths()["include"]
    command = [*compiler, *FLAGS, f"-I{include}", *map(str, sources), "-o", str(target), "-lm"]
    subprocess.run(command, check=True, capture_output=True, text=True)


class NativeBuildHook(BuildHookInterface):
    PLUGIN_NAME = "custom"

    def initialize(self, version: str, build_data: dict) -> None:
        if self.target_name != "wheel":
            return
        root = Path(self.root)
        name = "_kernel" + sysconfig.get_config_var("EXT_SUFFIX")
        if version == "editable":
            target = root / SOURCES[0].parent / name
            target.unlink(missing_ok=True)  # never a stale build beside a changed source
        else:
            target = Path(tempfile.mkdtemp(prefix="rvmon-native-")) / name
        try:
            compile_native(tuple(root / source for source in SOURCES), target)
        except (OSError, subprocess.CalledProcessError) as error:
            detail = getattr(error, "stderr", "") or str(error)
            if os.environ.get("RVMON_REQUIRE_NATIVE") == "1":
                raise RuntimeError(f"rvmon: compiling {SOURCES[0].parent} failed:\n{detail}") from error
            self.app.display_warning(f"rvmon: {SOURCES[0].parent} not compiled, the Python reference path will be used:\n{detail}")
            return
        build_data["pure_python"] = False
        build_data["infer_tag"] = True
        if version != "editable":
            build_data["force_include"][str(target)] = f"rvmon/kernel/{name}"
