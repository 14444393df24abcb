"""The package's layers: every import of every module (module level and inside functions,
read with ast, nothing run) goes down the list LAYERS, never up or sideways; nothing imports
the CLI but its entry points (`__main__` modules); no two modules import each other, however
far round. The checker is tested on planted trees too, so that it is shown to fail."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "spherical_robot"
# where the package's modules live (pyproject.toml / setup.py map these folders)
FOLDERS = {REPO / "validation": PACKAGE, REPO / "fmu_src" / "codegen": f"{PACKAGE}.codegen"}

# bottom first; a subpackage (or root module) imports only from layers below its own
LAYERS = (
    ("errors", "codegen"),      # the exceptions; the variable table and its generators
    ("model",),                 # scenarios, trajectory, rotations, population, equations
    ("fmu",),                   # build, fmi, icon, resources, ssp
    ("engines",),               # one contract: a scenario in, a Trajectory out
    ("report",),                # figures, documents, recordings, progress
    ("crosscheck",),
    ("cosim",),
    ("analysis",),
    ("campaign",),
    ("bench", "fuzz"),
    ("cli",),
)
ENTRY_POINTS = ("__main__",)    # run, never imported: they may import the CLI


def modules(folders: dict[Path, str]) -> dict[str, tuple[Path, bool]]:
    """{module name: (file, is a package's __init__)} of every .py file under the folders."""
    found = {}
    for folder, package in folders.items():
        for path in sorted(folder.rglob("*.py")):
            parts = [package, *path.relative_to(folder).with_suffix("").parts]
            is_package = parts[-1] == "__init__"
            found[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return found


def imports(name: str, path: Path, is_package: bool, known) -> set[str]:
    """The package's modules that `name` imports, lazily or not (from X import y: the module
    X.y where it is one, else X)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_package else name.split(".")[:-1]
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != PACKAGE:
                continue
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                out.add(sub if sub in known else target)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.split(".")[0] == PACKAGE)
    return out


def layer_of(module: str) -> str:
    """The subpackage (or root module) a module belongs to; the package's face is ''."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def violations(folders: dict[Path, str], layers=LAYERS) -> list[str]:
    """Every upward or sideways import, import of the CLI from below, and import cycle."""
    known = modules(folders)
    rank = {pkg: i for i, group in enumerate(layers) for pkg in group}
    graph = {name: imports(name, path, is_pkg, known) for name, (path, is_pkg) in known.items()}
    found = []
    for name, targets in sorted(graph.items()):
        entry = name.rsplit(".", 1)[-1] in ENTRY_POINTS
        here = layer_of(name)
        for target in sorted(targets):
            there = layer_of(target)
            if there in ("", here) or entry:     # the package's face (its version), its own layer
                continue
            if there == "cli":
                found.append(f"{name} imports the CLI ({target})")
            elif here not in rank or there not in rank:
                found.append(f"{name} -> {target}: {here or there!r} is in no layer of LAYERS")
            elif rank[there] >= rank[here]:
                found.append(f"{name} ({here}) imports {target} ({there}), "
                             f"{'a layer above' if rank[there] > rank[here] else 'a layer beside'} it")
    # cycles: a depth-first search that reports each back edge's loop
    state, stack = {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt not in graph or nxt == node:
                continue
            if state.get(nxt) == "open":
                loop = stack[stack.index(nxt):] + [nxt]
                found.append("import cycle: " + " -> ".join(loop))
            elif nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node)
    return found


def test_imports_only_go_down_and_nothing_imports_the_cli():
    assert violations(FOLDERS) == []


def test_every_subpackage_has_a_layer():
    packages = {layer_of(m) for m in modules(FOLDERS) if m.rsplit(".", 1)[-1] not in ENTRY_POINTS} - {""}
    ranked = {p for group in LAYERS for p in group}
    assert packages <= ranked, f"subpackages in no layer: {sorted(packages - ranked)}"


def _tree(tmp_path, files: dict[str, str]) -> dict[Path, str]:
    root = tmp_path / "pkg"
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return {root: PACKAGE}


PLANTED = {"__init__.py": "", "model/__init__.py": "", "engines/__init__.py": "",
           "cli/__init__.py": "", "model/scenarios.py": "X = 1\n",
           "engines/fmu.py": "from ..model import scenarios\n"}


def test_the_checker_finds_a_planted_upward_import(tmp_path):
    lazy_upward = "def f():\n    from ..engines import fmu\n    return fmu\n"
    found = violations(_tree(tmp_path, {**PLANTED, "model/trajectory.py": lazy_upward}))
    assert found == ["spherical_robot.model.trajectory (model) imports spherical_robot.engines.fmu "
                     "(engines), a layer above it"]


def test_the_checker_finds_an_import_of_the_cli(tmp_path):
    found = violations(_tree(tmp_path, {**PLANTED, "engines/ecos.py": "from .. import cli\n"}))
    assert found == ["spherical_robot.engines.ecos imports the CLI (spherical_robot.cli)"]
    # an entry point may
    assert violations(_tree(tmp_path / "b", {**PLANTED, "engines/__main__.py": "from ..cli import main\n"})) == []


def test_the_checker_finds_a_cycle_inside_one_layer(tmp_path):
    found = violations(_tree(tmp_path, {**PLANTED, "model/a.py": "from . import b\n",
                                        "model/b.py": "def f():\n    from .a import X\n"}))
    assert found == ["import cycle: spherical_robot.model.a -> spherical_robot.model.b -> spherical_robot.model.a"]


@pytest.mark.parametrize("source", ["from spherical_robot.cli import main\n", "import spherical_robot.cli\n"])
def test_absolute_imports_count_too(tmp_path, source):
    found = violations(_tree(tmp_path, {**PLANTED, "model/x.py": source}))
    assert len(found) == 1 and "imports the CLI" in found[0]
