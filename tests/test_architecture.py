"""The layering of docs/architecture.md holds: no module imports from a later layer.

Parses every module under src/cttm with `ast` (nothing is imported) and checks each
`import cttm...` against the layer order; also checks the special rules (models never
imports data; snn and descriptors know nothing of data, features or encoding), that
optional heavy dependencies are only imported inside functions, that the import graph of
cttm modules has no circle, and that no module imports another module's private names.
"""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "cttm"
LAYERS = ["foundation", "data", "features", "encoding", "snn", "descriptors", "models",
          "anchors", "evaluation", "study", "outputs", "cli"]
FOUNDATION = {"_types", "exceptions", "_validation", "config", "_version", "_prefix",
              "_parallel", "_lazy"}
FORBIDDEN = {
    "models": {"data"},
    "anchors": {"data"},
    "snn": {"data", "features", "encoding"},
    "descriptors": {"data", "features", "encoding"},
}
LAZY_ONLY = {"pyxdf", "pylsl", "pympi", "dask", "distributed", "matplotlib", "brian2",
             "starlette", "uvicorn", "aeon", "tslearn"}
# The observer study's web framework is imported by cttm.study alone.
WEB_FRAMEWORK = {"starlette", "uvicorn"}


def layer_of(module: str) -> str:
    parts = module.split(".")
    if parts[0] != "cttm" or len(parts) == 1:
        return "public"
    head = parts[1]
    if head in FOUNDATION:
        return "foundation"
    if head in LAYERS and head != "outputs":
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
MODULE_NAMES = {module_name(p): p for p in MODULES}


def module_level(body):
    """Import statements run when the module is imported (also under if / try)."""
    for node in body:
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node
        elif isinstance(node, ast.If | ast.Try):
            blocks = [node.body, node.orelse, getattr(node, "finalbody", [])]
            blocks += [h.body for h in getattr(node, "handlers", [])]
            for block in blocks:
                yield from module_level(block)


def import_graph(only_module_level: bool) -> dict[str, set[str]]:
    """cttm module → the cttm modules it imports (`from pkg import module` counts)."""
    graph = {}
    for module, path in MODULE_NAMES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        nodes = module_level(tree.body) if only_module_level else ast.walk(tree)
        deps = set()
        for node in nodes:
            if not isinstance(node, ast.Import | ast.ImportFrom):
                continue
            for _, target in imports(ast.Module(body=[node], type_ignores=[]), module,
                                     path.name == "__init__.py"):
                deps.add(target)
                if isinstance(node, ast.ImportFrom):
                    deps.update(f"{target}.{a.name}" for a in node.names)
        graph[module] = {d for d in deps if d in MODULE_NAMES and d != module}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle as [m0, m1, ..., m0], or None (depth-first search)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        path.pop()
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state and (found := visit(start)):
            return found
    return None


def private_imports(tree: ast.AST, module: str, is_package: bool):
    """(line, target, name) of every `_name` imported from another cttm module."""
    for node in ast.walk(tree):
        if not isinstance(node, ast.ImportFrom):
            continue
        for _, target in imports(ast.Module(body=[node], type_ignores=[]), module, is_package):
            if not target.startswith("cttm") or target == module:
                continue
            for alias in node.names:
                if alias.name.startswith("_") and not alias.name.startswith("__"):
                    yield node.lineno, target, alias.name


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


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(SRC)))
def test_only_the_study_imports_the_web_framework(path):
    module = module_name(path)
    if module.startswith("cttm.study"):
        return
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node, target in imports(tree, module, path.name == "__init__.py"):
        assert target.split(".")[0] not in WEB_FRAMEWORK, (
            f"{module} imports {target} (line {node.lineno}); the web framework belongs to "
            "cttm.study")


def test_the_checker_catches_a_forbidden_import():
    bad = "from cttm.data.events import EventSet\n"
    tree = ast.parse(bad)
    targets = [t for _, t in imports(tree, "cttm.models.cttm", False)]
    assert layer_of(targets[0]) in FORBIDDEN["models"]
    assert LAYERS.index(layer_of("cttm.evaluation.loso")) > LAYERS.index(
        layer_of("cttm.snn.simulate"))
    assert LAYERS.index(layer_of("cttm.evaluation.loso")) < LAYERS.index(
        layer_of("cttm.study.plan")) < LAYERS.index(layer_of("cttm.report"))
    # The command line is the last layer: nothing of the library imports it.
    assert layer_of("cttm.cli.live") == "cli"
    assert LAYERS.index(layer_of("cttm.deploy")) < LAYERS.index(layer_of("cttm.cli"))


def test_importing_models_does_not_import_data():
    import subprocess
    import sys

    code = ("import sys, cttm.models; "
            "print(','.join(m for m in sys.modules if m.startswith('cttm.data')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "", f"importing cttm.models imported {out}"


@pytest.mark.parametrize("only_module_level", [True, False], ids=["module-level", "all"])
def test_the_import_graph_has_no_circle(only_module_level):
    # Module level: a circle makes import order matter. All imports (those inside
    # functions too): a circle means two modules own parts of each other.
    cycle = find_cycle(import_graph(only_module_level))
    assert cycle is None, "import circle: " + " -> ".join(cycle)


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(SRC)))
def test_no_module_imports_private_names_of_another(path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = list(private_imports(tree, module_name(path), path.name == "__init__.py"))
    assert not found, (
        f"{path.relative_to(SRC)} imports private names of other modules: "
        + ", ".join(f"{name} from {target} (line {line})" for line, target, name in found)
        + "; make them public in the defining module or move them to a shared module")


def test_the_checkers_catch_a_circle_and_a_private_import():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None
    tree = ast.parse("from cttm.data.annotations import _pympi, read_annotations\n"
                     "from .segment import _TIME_TOLERANCE_S\n")
    found = list(private_imports(tree, "cttm.data.elan", False))
    assert found == [(1, "cttm.data.annotations", "_pympi"),
                     (2, "cttm.data.segment", "_TIME_TOLERANCE_S")]
    lazy = ast.parse("def f():\n    from cttm.cli import console\n")
    assert not list(module_level(lazy.body)) and any(
        isinstance(n, ast.ImportFrom) for n in ast.walk(lazy))
