"""The package's layering: the core never imports the edges, and the spec language stays light."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "rvmon"
CORE = ["monitor", "dsl", "temporal"]
EDGES = ("rvmon.io", "rvmon.evidence", "rvmon.views", "rvmon.cli")


def _imports(path: Path) -> list[str]:
    names = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.append(node.module)
        elif isinstance(node, ast.Import):
            names.extend(alias.name for alias in node.names)
    return names


@pytest.mark.parametrize("package", CORE)
def test_the_core_never_imports_the_edges(package):
    offending = [
        f"{path.relative_to(SRC)}: {name}"
        for path in sorted((SRC / package).rglob("*.py"))
        for name in _imports(path)
        if name.startswith(EDGES)
    ]
    assert offending == []


HEAVY = ("numpy", "scipy", "shapely", "pydantic")


def test_the_spec_language_and_the_facade_import_neither_numpy_nor_scipy_nor_pydantic():
    code = f"import sys, rvmon, rvmon.dsl; rvmon.load_spec; print(sorted(m for m in {HEAVY} if m in sys.modules))"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]"


def test_rvmon_check_loads_only_what_checking_needs():
    spec = Path(__file__).resolve().parent.parent / "specs" / "model_car.rv"
    code = (
        "import sys\nfrom rvmon.cli import main\n"
        f"code = main(['check', {str(spec)!r}])\n"
        f"print(code, sorted(m for m in {HEAVY} if m in sys.modules), file=sys.stderr)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stderr.strip() == "0 []"


def test_rvmon_run_on_the_compiled_loops_loads_none_of_them_either(tmp_path):
    from rvmon import kernel

    if kernel.compiled is None:
        pytest.skip("the Python definitions use numpy and scipy")
    root = Path(__file__).resolve().parent.parent
    drive = root / "specs" / "scenarios" / "ts2_pedestrian_inside_roi.jsonl"
    code = (
        "import sys\nfrom rvmon.cli import main\n"
        f"code = main(['run', '-q', {str(root / 'specs' / 'model_car.rv')!r}, {str(drive)!r}, '-o', {str(tmp_path / 'out.jsonl')!r}])\n"
        f"print(code, sorted(m for m in {HEAVY} if m in sys.modules), file=sys.stderr)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stderr.strip().splitlines()[-1] == "0 []"


def test_the_facade_is_the_documented_api():
    import rvmon

    assert rvmon.compile.__name__ == "compile_spec" and rvmon.__version__ != "0.0.0+unknown"
    for name in rvmon.__all__:
        assert getattr(rvmon, name) is not None


def test_the_facade_names_each_export_once_and_its_type_checking_imports_are_the_same():
    """__all__ is derived from _EXPORTS; the imports for type checkers name the same objects."""
    import rvmon

    assert rvmon.__all__ == sorted([*rvmon._EXPORTS, "__version__"])
    tree = ast.parse(Path(rvmon.__file__).read_text())
    (block,) = [n for n in tree.body if isinstance(n, ast.If) and getattr(n.test, "id", "") == "TYPE_CHECKING"]
    imported = {(a.asname or a.name): (node.module, a.name) for node in block.body for a in node.names}
    assert imported == dict(rvmon._EXPORTS)


#: The layers, lowest first: a module may import its own layer and those below, never one above.
LAYERS = [
    {"kernel"},  # imports nothing else of rvmon (below)
    {"diagnostics", "units", "grammars", "shipped_specs"},
    {"dsl", "temporal", "monitor"},  # the core (its own order inside: tests above and issue 31)
    {"io", "views"},
    {"evidence"},
    {"calibration", "fleet", "lsp"},
    {"cli", "__main__"},
]


def _layer(package: str) -> int:
    return next(k for k, names in enumerate(LAYERS) if package in names)


def test_no_package_imports_from_a_layer_above_its_own():
    """The tree reads as the pipeline: evidence never imports the command line (the paper's table is
    evidence code, rvmon.evidence.paper), the core never an adapter, an adapter never the CLI."""
    offending = []
    for path in sorted(SRC.rglob("*.py")):
        parts = path.relative_to(SRC).with_suffix("").parts
        if parts[0] == "__init__":
            continue  # the facade names the public API of every layer
        own = _layer(parts[0])
        for name in _imports(path):
            if name.startswith("rvmon.") and _layer(name.split(".")[1]) > own:
                offending.append(f"{path.relative_to(SRC)}: {name}")
    assert offending == []


def test_the_kernel_imports_nothing_of_rvmon_and_temporal_reaches_it_without_the_monitor():
    kernel = [f"{p.relative_to(SRC)}: {n}" for p in sorted((SRC / "kernel").rglob("*.py")) for n in _imports(p) if n.startswith("rvmon")]
    assert kernel == [] or all(n.endswith(": rvmon.kernel") for n in kernel), kernel
    temporal = [f"{p.relative_to(SRC)}: {n}" for p in sorted((SRC / "temporal").rglob("*.py")) for n in _imports(p)]
    assert not [t for t in temporal if "rvmon.monitor" in t], temporal


def test_the_bindings_stub_names_exactly_what_it_exposes():
    """src/rvmon/kernel/_kernel.pyi: every function of the compiled module, and nothing it lacks (its classes
    are the types the functions return)."""
    from rvmon import kernel

    if kernel.compiled is None:
        pytest.skip("the compiled kernels are not built")
    tree = ast.parse((SRC / "kernel" / "_kernel.pyi").read_text())
    stubbed = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    exposed = {name for name in dir(kernel.compiled) if not name.startswith("_")}
    assert stubbed == exposed


def test_the_reference_has_the_bindings_signatures():
    """src/rvmon/kernel/reference.py: a function of the stub's name and positional parameters for every function the
    binding exposes, and no other public function (the temporal automata's reference is rvmon.temporal.stepping)."""
    stub = ast.parse((SRC / "kernel" / "_kernel.pyi").read_text())
    reference = ast.parse((SRC / "kernel" / "reference.py").read_text())

    def signatures(tree):
        return {
            n.name: [a.arg for a in [*n.args.posonlyargs, *n.args.args]]
            for n in tree.body
            if isinstance(n, ast.FunctionDef) and not n.name.startswith("_")
        }

    expected = {name: args for name, args in signatures(stub).items() if name != "temporal_kernel"}
    helpers = {"move", "block"}  # Mover's move beside align, and the pair test the matching's window-query loop shares
    defined = {name: args for name, args in signatures(reference).items() if name not in helpers}
    assert defined == expected
