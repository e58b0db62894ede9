"""The layering of docs/architecture.md holds: no module imports from a later layer.

Parses every module under src/cttm with `ast` (nothing is imported) and checks each
`import cttm...` against the layer order; also checks the special rules (models never
imports data; snn and descriptors know nothing of data, features or encoding) and that
optional heavy dependencies are only imported inside functions.
"""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "cttm"
LAYERS = ["foundation", "data", "features", "encoding", "snn", "descriptors", "models",
          "evaluation", "outputs"]
FOUNDATION = {"_types", "exceptions", "_validation", "config", "_version"}
FORBIDDEN = {
    "models": {"data"},
    "snn": {"data", "features", "encoding"},
    "descriptors": {"data", "features", "encoding"},
}
LAZY_ONLY = {"pyxdf", "pylsl", "pympi", "dask", "distributed", "matplotlib", "brian2"}


def layer_of(module: str) -> str:
    parts = module.split(".")
    if parts[0] != "cttm" or len(parts) == 1:
        return "public"
    head = parts[1]
    if head in FOUNDATION:
        return "foundation"
    if head in LAYERS:
        return head
    return "outputs"


def module_name(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports(tree: ast.AST, module: str, is_package: bool):
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".") if is_package else module.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                yield node, ".".join(base + ([node.module] if node.module else []))
            elif node.module:
                yield node, node.module


MODULES = sorted(SRC.rglob("*.py"))


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(SRC)))
def test_module_imports_only_from_earlier_layers(path):
    module = module_name(path)
    own = layer_of(module)
    if own == "public":
        return  # cttm/__init__.py is the public surface and may re-export any layer
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node, target in imports(tree, module, path.name == "__init__.py"):
        if not target.startswith("cttm"):
            continue
        other = layer_of(target)
        if other == "public":
            pytest.fail(f"{module} imports the top-level cttm package (line {node.lineno}); "
                        "import the defining module instead")
        assert LAYERS.index(other) <= LAYERS.index(own), (
            f"{module} (layer {own}) imports {target} (layer {other}) at line {node.lineno}")
        assert other not in FORBIDDEN.get(own, set()), (
            f"{module} (layer {own}) must not import {target} (line {node.lineno})")


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(SRC)))
def test_optional_dependencies_are_imported_lazily(path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in tree.body:  # module level only: imports inside functions are lazy
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names = [node.module]
        for name in names:
            assert name.split(".")[0] not in LAZY_ONLY, (
                f"{path.relative_to(SRC)} imports {name} at module level (line {node.lineno})")


def test_the_checker_catches_a_forbidden_import():
    bad = "from cttm.data.events import EventSet\n"
    tree = ast.parse(bad)
    targets = [t for _, t in imports(tree, "cttm.models.cttm", False)]
    assert layer_of(targets[0]) in FORBIDDEN["models"]
    assert LAYERS.index(layer_of("cttm.evaluation.loso")) > LAYERS.index(
        layer_of("cttm.snn.simulate"))


def test_importing_models_does_not_import_data():
    import subprocess
    import sys

    code = ("import sys, cttm.models; "
            "print(','.join(m for m in sys.modules if m.startswith('cttm.data')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "", f"importing cttm.models imported {out}"
