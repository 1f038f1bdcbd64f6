"""The runtime (src/rvmon/kernel/runtime/) is the pure C99 that vehicle monitors link: held to that here.

Strict C99 with every warning an error, no Python, and no symbol beyond <math.h> and <string.h>: no heap,
no I/O, no errno. (What it computes is held to the Python definitions by test_native.py and
test_back_to_back.py through the binding, which links this very file.)
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

RUNTIME = Path(__file__).resolve().parents[1] / "src" / "rvmon" / "kernel" / "runtime"
SOURCES = sorted(RUNTIME.glob("*.c"))
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-ffp-contract=off", "-O2", "-c"]
#: What the object may take from its C library: <math.h> and the memory functions of <string.h>.
ALLOWED = {"atan2", "hypot", "sqrt", "sin", "cos", "sincos", "fabs", "rint", "trunc", "memchr", "memcmp", "memset", "memcpy"}
COMPILERS = [c for c in ("gcc", "clang") if shutil.which(c)]


def _undefined(obj: Path) -> set[str]:
    listing = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True).stdout
    return {line.split()[-1] for line in listing.splitlines() if line.strip()}


@pytest.mark.skipif(not COMPILERS, reason="no C compiler")
@pytest.mark.parametrize("compiler", COMPILERS)
def test_the_runtime_is_strict_c99_and_needs_nothing_but_math_and_memory_functions(compiler, tmp_path):
    assert SOURCES, RUNTIME
    for source in SOURCES:
        obj = tmp_path / (source.stem + ".o")
        built = subprocess.run([compiler, *STRICT, str(source), "-o", str(obj)], capture_output=True, text=True)
        assert built.returncode == 0, built.stderr
        if shutil.which("nm"):
            assert _undefined(obj) <= ALLOWED, _undefined(obj) - ALLOWED


@pytest.mark.skipif(not COMPILERS, reason="no C compiler")
def test_the_runtime_builds_without_sse2_too(tmp_path):
    """The portable paths (no SSE2, no GCC builtins) compile as well: what a Cortex-R target takes."""
    compiler = COMPILERS[0]
    for source in SOURCES:
        built = subprocess.run([compiler, *STRICT, "-U__SSE2__", "-mno-sse2", str(source), "-o", str(tmp_path / "x.o")],
                               capture_output=True, text=True)
        if "unrecognized" in built.stderr or "unknown argument" in built.stderr:
            pytest.skip(f"{compiler} takes no -mno-sse2 here")
        assert built.returncode == 0, built.stderr


def test_the_runtime_knows_nothing_of_python_nor_of_the_heap():
    for path in [*SOURCES, *RUNTIME.glob("*.h")]:
        text = path.read_text()
        code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)  # comments may name the definitions
        assert "Python.h" not in code and not re.search(r"\bPy[A-Z_]", code), path
        assert not re.search(r"\b(malloc|calloc|realloc|free|printf|fprintf|errno)\b", code), path
        # no mutable state at file scope: a static that is not a function and not const
        assert not re.search(r"^static\b(?!\s+const\b)[^(\n]*[;=]", code, flags=re.M), path
        assert "__int128" not in code, path
