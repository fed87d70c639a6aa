"""The import rules of ../shared/DESIGN.md and ARCHITECTURE.md, on the module graph of the one
package MotionNet is: pure packages never import Blender, every import follows the allowed
direction, the package's modules import each other relatively and never in a cycle, and every
module of the Blender layer uses bpy (the rest belongs in a pure package)."""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BLENDER = {"bpy", "mathutils", "bpy_extras", "bmesh", "gpu", "blf", "aud"}
PACKAGES = {"motionnet_addon", "node_tree", "physics", "robot", "handnet", "controllers"}
# package -> the project packages and third-party modules it may import (DESIGN.md "Layers")
ALLOWED = {
    "node_tree": {"numpy"},
    # dask: optional, only for cluster runs of the sampling search (issue 4); numba: the
    # controller's 1200 Hz step kernel, a runtime dependency bundled in the extension
    "physics": {"node_tree", "mujoco", "numpy", "dask", "numba"},
    "robot": {"numpy", "serial"},
    "handnet": {"numpy", "cv2", "mujoco"},
    "controllers": {"node_tree", "physics", "numpy"},
    "motionnet_addon": {"node_tree", "physics", "robot", "handnet", "numpy", "mujoco",
                        "serial", "cv2"} | BLENDER,
}
# package -> the only modules of an otherwise forbidden project package it may import: the shared
# helpers every save, every file read and every error message uses (atomic saves, checked JSON
# values, short value excerpts)
SHARED_HELPERS = {"node_tree.atomic_file", "node_tree.checked", "node_tree.text"}
ALLOWED_MODULES = {
    "robot": SHARED_HELPERS,
    "handnet": SHARED_HELPERS,
}
# Modules of the Blender layer that import no bpy, each for its reason; everything else that
# needs no bpy lives in a pure package, tested without Blender.
NO_BPY = {
    # where the add-on is installed and which OpenCV fits this Blender: read before bpy is
    "motionnet_addon.loader": "the package's location and names, for every feature",
    # the add-on's typed errors, raised by the glue and caught by its operators
    "motionnet_addon.errors": "the Blender layer's own error types",
    # drives bpy data through the glue modules it imports (armature, F-curves, node trees):
    # the Blender side of a run
    "motionnet_addon.simulation.runner": "steps a run of the scene's character and tree",
    # the values nodes draw while a run goes on, keyed by their tree's session_uid
    "motionnet_addon.nodes.live": "what each node shows during a run",
    # the place of every MotionNet panel (a mixin: a bpy.types.Panel base would be registered)
    "motionnet_addon.ui.sidebar": "the sidebar tab's space, region and category",
}
# third-party modules imported only lazily, from a dev/optional pin (not bundled)
OPTIONAL = {"dask"}
STDLIB = set(__import__("sys").stdlib_module_names)


@dataclass(frozen=True)
class Import:
    line: int
    name: str  # a project module without the parent ("physics.simulation"), or a top-level
    internal: bool  # a module of the package (relative import), else another top-level name
    absolute_self: bool = False  # a package's own module imported absolutely


def module_name(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_module(name: str, root: Path) -> bool:
    folder = root.joinpath(*name.split("."))
    return folder.with_suffix(".py").is_file() or (folder / "__init__.py").is_file()


def imports_of(path: Path, root: Path = ROOT) -> list[Import]:
    """Every import of a file, at any depth (a function's imports count as much as the top's),
    less those under `if TYPE_CHECKING:`.

    A relative import names the modules it loads (`from . import tree` in nodes/props.py gives
    `motionnet_addon.nodes.tree`); an absolute one its top-level name, flagged when it is one of
    the package's own (which must be imported relatively, to load under the one parent).
    """
    relative = path.relative_to(root)
    package = list(relative.parts[:-1])
    found: list[Import] = []
    tree = ast.parse(path.read_text(), filename=str(path))
    typing_only = {id(inner) for node in ast.walk(tree)
                   if isinstance(node, ast.If) and ast.unparse(node.test) == "TYPE_CHECKING"
                   for inner in ast.walk(node)}
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue  # `if TYPE_CHECKING:` imports never run
        if isinstance(node, ast.Import):
            for alias in node.names:
                top = alias.name.split(".")[0]
                found.append(Import(node.lineno, alias.name, False,
                                    top in PACKAGES or top == "motionnet"))
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            top = node.module.split(".")[0]
            found.append(Import(node.lineno, node.module, False,
                                top in PACKAGES or top == "motionnet"))
        elif isinstance(node, ast.ImportFrom):
            base = package[:len(package) - node.level + 1]
            if len(base) < len(package) - node.level + 1:
                found.append(Import(node.lineno, "<beyond the package>", True))
                continue
            stem = ".".join(base + ([node.module] if node.module else []))
            for alias in node.names:
                target = f"{stem}.{alias.name}" if stem else alias.name
                name = target if _is_module(target, root) else stem
                found.append(Import(node.lineno, name, True))
    return found


def violations(package: str, root: Path = ROOT) -> list[str]:
    """Imports of `package` that break the layer rules or import the package absolutely."""
    problems = []
    for path in sorted((root / package).rglob("*.py")):
        where = path.relative_to(root)
        for imported in imports_of(path, root):
            top = imported.name.split(".")[0]
            if imported.absolute_self:
                problems.append(f"{where}:{imported.line} imports {imported.name} absolutely "
                                "(the package's own modules are imported relatively)")
                continue
            if top in STDLIB or top == "__future__" or top == package:
                continue
            if top in ALLOWED[package] or imported.name in ALLOWED_MODULES.get(package, ()):
                continue
            if not imported.internal and top in PACKAGES:
                continue  # reported as absolute_self
            shown = imported.name if top in PACKAGES and ALLOWED_MODULES.get(package) else top
            problems.append(f"{where}:{imported.line} imports {shown}")
    return problems


def module_graph(root: Path = ROOT) -> dict[str, set[str]]:
    """module -> the package's modules its imports run: the target and each package above it
    that the importer is not inside (Python runs their __init__ first)."""
    graph: dict[str, set[str]] = {}
    files = [path for package in PACKAGES if (root / package).is_dir()
             for path in (root / package).rglob("*.py")]
    for path in files:
        name = module_name(path, root)
        own = name.split(".")
        ancestors = {".".join(own[:end]) for end in range(1, len(own) + 1)}
        edges = graph.setdefault(name, set())
        for imported in imports_of(path, root):
            if not imported.internal or imported.name.startswith("<"):
                continue
            parts = imported.name.split(".")
            for end in range(1, len(parts) + 1):
                target = ".".join(parts[:end])
                if target not in ancestors or end == len(parts) and target != name:
                    edges.add(target)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for other in sorted(graph.get(node, ())):
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in on_stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return sorted(found)


def modules_without_bpy(root: Path = ROOT) -> list[str]:
    """Modules of the Blender layer that import none of Blender's modules, less the package
    __init__ files (registration lists) and NO_BPY."""
    found = []
    for path in sorted((root / "motionnet_addon").rglob("*.py")):
        name = module_name(path, root)
        if path.name == "__init__.py" or name in NO_BPY:
            continue
        tops = {imported.name.split(".")[0] for imported in imports_of(path, root)
                if not imported.internal}
        if not tops & BLENDER:
            found.append(name)
    return found


@pytest.mark.parametrize("package", sorted(PACKAGES))
def test_package_imports_follow_design(package: str) -> None:
    assert (ROOT / package / "__init__.py").exists()
    assert violations(package) == []


def test_no_import_cycle_between_modules() -> None:
    graph = module_graph()
    assert len(graph) > 150
    assert cycles(graph) == []


def test_every_module_of_the_blender_layer_uses_bpy() -> None:
    assert modules_without_bpy() == []
    assert all(_is_module(name, ROOT) for name in NO_BPY)  # no stale exception


def test_the_blender_layer_imports_at_the_top() -> None:
    """Imports at the top of modules, so that what a module needs is in one place; MuJoCo, numba
    and OpenCV, and the modules that import them, load through `loader.load` on first use,
    which keeps enabling the add-on cheap (tests/blender/test_registration.py measures it)."""
    inside = []
    for path in sorted((ROOT / "motionnet_addon").rglob("*.py")):
        if path == ROOT / "motionnet_addon" / "loader.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                inside += [f"{path.relative_to(ROOT)}:{inner.lineno}" for inner in ast.walk(node)
                           if isinstance(inner, ast.Import | ast.ImportFrom)]
    assert inside == []


def test_the_blender_layer_is_arranged_by_feature() -> None:
    """At most three shared modules beside __init__.py; six or more feature packages, each
    with a README and a MODULES list the registration is built from."""
    addon = ROOT / "motionnet_addon"
    shared = sorted(p.name for p in addon.glob("*.py") if p.name != "__init__.py")
    assert len(shared) <= 3, shared
    features = sorted(p for p in addon.iterdir() if (p / "__init__.py").is_file())
    assert len(features) >= 6
    for feature in features:
        assert (feature / "README.md").is_file(), feature.name
        assert "MODULES = " in (feature / "__init__.py").read_text(), feature.name


def test_outside_the_package_imports_name_the_parent() -> None:
    """tests, bench and tools import `motionnet.<package>`, never a top-level node_tree or
    physics (which would load a second copy of a module under another name)."""
    problems = []
    for folder in ("tests", "bench", "tools"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            for imported in imports_of(path, ROOT):
                if not imported.internal and imported.name.split(".")[0] in PACKAGES:
                    problems.append(f"{path.relative_to(ROOT)}:{imported.line} imports "
                                    f"{imported.name}")
    assert problems == []


def _table(text: str, heading: str) -> dict[str, list[str]]:
    """The rows of the first table under `heading` in a Markdown text: name -> cells."""
    section = text.split(f"\n## {heading}\n", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in section.splitlines():
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if line.startswith("| `"):
            rows[cells[0].strip("`").rstrip("/")] = cells[1:]
    return rows


def test_the_architecture_notes_are_true() -> None:
    """ARCHITECTURE.md names every folder with what it may import, as ALLOWED says, and every
    feature of the Blender layer."""
    text = (ROOT / "ARCHITECTURE.md").read_text()
    folders = _table(text, "Folders")
    for package, allowed in ALLOWED.items():
        if package == "motionnet_addon":
            continue  # "everything above, bpy"
        cell = folders[package][-1].split(";")[0]  # "; node_tree's shared helpers" aside
        named = {part.split("(")[0].strip() for part in cell.split(",")}
        assert named == allowed, (package, named)
    assert set(folders) >= PACKAGES | {"bench", "tests", "tools"}
    features = _table(text, "The Blender layer, by feature")
    assert set(features) == {p.name for p in (ROOT / "motionnet_addon").iterdir()
                             if (p / "__init__.py").is_file()}


def test_checker_catches_bad_imports(tmp_path: Path) -> None:
    """The rules must be able to fail: bpy in a pure package, an upward import, an absolute
    import of a sibling."""
    (tmp_path / "physics").mkdir()
    (tmp_path / "physics" / "bad.py").write_text(
        "import numpy\nfrom bpy import types\nimport mathutils.geometry\n"
        "from ..motionnet_addon import panels\nfrom . import character\n"
        "from node_tree.graph import Graph\n"
    )
    assert violations("physics", tmp_path) == [
        "physics/bad.py:2 imports bpy",
        "physics/bad.py:3 imports mathutils",
        "physics/bad.py:4 imports motionnet_addon",
        "physics/bad.py:6 imports node_tree.graph absolutely (the package's own modules are "
        "imported relatively)",
    ]


def test_checker_catches_a_cycle_and_a_module_without_bpy(tmp_path: Path) -> None:
    addon = tmp_path / "motionnet_addon"
    (addon / "nodes").mkdir(parents=True)
    (addon / "__init__.py").write_text("")
    (addon / "nodes" / "__init__.py").write_text("from . import convert, props\n")
    (addon / "nodes" / "props.py").write_text("import bpy\n\ndef f():\n    from . import convert\n")
    (addon / "nodes" / "convert.py").write_text("import bpy\nfrom .props import f\n")
    (addon / "nodes" / "pure.py").write_text("import numpy\nfrom .props import f\n")
    (addon / "nodes" / "ok.py").write_text("from bpy.types import Node\nfrom . import props\n")
    assert cycles(module_graph(tmp_path)) == [["motionnet_addon.nodes.convert",
                                               "motionnet_addon.nodes.props"]]
    assert modules_without_bpy(tmp_path) == ["motionnet_addon.nodes.pure"]


@pytest.mark.parametrize("package", ["robot", "handnet"])
def test_robot_and_handnet_may_import_only_the_shared_helpers(package: str,
                                                             tmp_path: Path) -> None:
    """robot and handnet may use node_tree's atomic saves and excerpts, nothing else of it."""
    (tmp_path / package).mkdir()
    (tmp_path / package / "ok.py").write_text(
        "from ..node_tree.atomic_file import atomic_write_text\n"
        "from ..node_tree.text import excerpt\nfrom ..node_tree import atomic_file, text\n")
    (tmp_path / package / "bad.py").write_text(
        "from ..node_tree.graph import Graph\nfrom ..node_tree import errors\n"
        "from ..physics.search import archive\n")
    for name in ("atomic_file", "text", "graph", "errors"):
        (tmp_path / "node_tree").mkdir(exist_ok=True)
        (tmp_path / "node_tree" / f"{name}.py").write_text("")
    assert violations(package, tmp_path) == [
        f"{package}/bad.py:1 imports node_tree.graph",
        f"{package}/bad.py:2 imports node_tree.errors",
        f"{package}/bad.py:3 imports physics.search",
    ]


def test_root_init_only_registers() -> None:
    tree = ast.parse((ROOT / "__init__.py").read_text())
    functions = {node.name for node in tree.body if isinstance(node, ast.FunctionDef)}
    assert functions == {"register", "unregister"}
    top_imports = [node for node in tree.body if isinstance(node, ast.Import | ast.ImportFrom)]
    assert top_imports == []  # motionnet_addon is imported inside register()


def test_allowed_third_party_modules_are_runtime_pins() -> None:
    """A module a package may import at run time comes from a pin in [project].dependencies,
    which the extension zips bundle (tools/build_extension.py): numba in dev-only pins would
    pass here and fail in a plain Blender."""
    import importlib.metadata
    import tomllib

    from packaging.requirements import Requirement
    from packaging.utils import canonicalize_name

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    runtime = {canonicalize_name(Requirement(line).name) for line in project["dependencies"]}
    providers = importlib.metadata.packages_distributions()
    modules = set().union(*ALLOWED.values()) - PACKAGES - BLENDER - OPTIONAL
    assert {"numba", "mujoco", "numpy", "cv2", "serial"} <= modules
    missing = {module for module in modules
               if not {canonicalize_name(d) for d in providers.get(module, [])} & runtime}
    assert missing == set()
