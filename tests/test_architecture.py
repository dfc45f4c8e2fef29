"""The package layout is the architecture: imports point down the layers, never in a cycle, and
no module reaches into another for a private name (docs/architecture.md); nor does a function
grow past eighty lines.

Every import counts, top-level or inside a function: the graph is read from the source, so an
import made lazily to dodge a cycle is still an edge here.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("vivae_gym", "hyper_trainers")

#: hyper_trainers' layers, lowest first: a module may import its own subpackage and lower layers
LAYERS = (
    ("version",),
    ("core",),
    ("neat", "gp"),
    ("algorithms",),
    ("runs",),
    ("evolution", "baselines"),
    ("training",),
    ("study",),
    ("cli",),
)
#: the subpackages that may import vivae_gym directly (the rest use it through Gymnasium's API)
MAY_IMPORT_VIVAE = ("study", "cli")
#: core's evaluators, one module each on a shared base; only ``auto`` (serial or process, as its
#: probe says) builds on another, and the package (the registry) imports them all
EVALUATORS = "hyper_trainers.core.evaluators"
EVALUATOR_MODULES = ("serial", "process", "ray", "auto")
COMPOSED = {"auto": ("serial", "process")}

#: vivae_gym's layers, lowest first (docs/architecture.md's table): a module may import its own
#: layer and lower ones; "" is the package root
VIVAE_LAYERS = (
    ("scenario",),
    ("raster", "damping", "robot", "control", "kernels", "chipmunk", "memory", "world"),
    ("sensors", "rays", "lookup", "config", "progress", "simulation"),
    ("rendering",),
    ("checks", "faces", "keys", "env", "vector_env", "parallel"),
    ("", "demo", "play"),
)
#: the modules that draw, the only ones that may import pygame
DRAWING = ("vivae_gym.rendering", "vivae_gym.demo", "vivae_gym.play")
#: what only vivae_gym.chipmunk may use: pymunk's C layer (its cffi handles and batch module)
CHIPMUNK_IMPORTS = ("pymunk.batch", "cffi", "llvmlite")
CHIPMUNK_HANDLES = ("_body", "_space", "_shape")
#: the packages whose functions must fit in MAX_FUNCTION_LINES
LONG_FUNCTION_PACKAGES = ("vivae_gym", "hyper_trainers")
MAX_FUNCTION_LINES = 80


@dataclass(frozen=True)
class Edge:
    source: str  # importing module
    target: str  # imported module
    line: int
    private: tuple[str, ...]  # private names taken from the target


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            found[module_name(path)] = path
    return found


def is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def edges_of(name: str, path: Path, known: dict[str, Path]) -> list[Edge]:
    """Every import of one of our modules in ``path``, resolved to the module it loads."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    edges: list[Edge] = []
    aliases: dict[str, str] = {}  # local name → our module it is bound to
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name in known:
                    edges.append(Edge(name, alias.name, node.lineno, ()))
                    aliases[alias.asname or alias.name] = alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                origin = ".".join(base + ([node.module] if node.module else []))
            else:
                origin = node.module or ""
            if origin not in known:
                continue
            for alias in node.names:
                sub = f"{origin}.{alias.name}"
                if sub in known:  # `from package import module`
                    edges.append(Edge(name, sub, node.lineno, ()))
                    aliases[alias.asname or alias.name] = sub
                else:
                    private = (alias.name,) if is_private(alias.name) else ()
                    edges.append(Edge(name, origin, node.lineno, private))
    for node in ast.walk(tree):  # module._private through a name bound to one of our modules
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id in aliases
            and is_private(node.attr)
        ):
            edges.append(Edge(name, aliases[node.value.id], node.lineno, (node.attr,)))
    return [e for e in edges if e.target != name or e.private]


@pytest.fixture(scope="module")
def graph() -> list[Edge]:
    known = modules()
    return [edge for name, path in known.items() for edge in edges_of(name, path, known)]


def where(edge: Edge) -> str:
    return f"{edge.source} (line {edge.line}) -> {edge.target}"


def cycles(edges: list[Edge]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    succ: dict[str, set[str]] = {}
    for e in edges:
        succ.setdefault(e.source, set()).add(e.target)
        succ.setdefault(e.target, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(succ[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(succ):
        if v not in index:
            visit(v)
    return found


def layer_of(module: str) -> tuple[int, str] | None:
    """(layer, subpackage) of a hyper_trainers module; None for the package root."""
    parts = module.split(".")
    if parts[0] != "hyper_trainers" or len(parts) == 1:
        return None
    for level, names in enumerate(LAYERS):
        if parts[1] in names:
            return level, parts[1]
    raise AssertionError(f"{module}: not in any layer of tests/test_architecture.py's LAYERS")


def test_the_graph_sees_the_imports(graph):
    # the test is only as good as its parser: it must see lazy and relative imports
    pairs = {(e.source, e.target) for e in graph}
    assert ("hyper_trainers.cli", "hyper_trainers.cli.train") not in pairs  # importlib by name
    assert ("hyper_trainers.gp.individual", "hyper_trainers.gp.symbolic") in pairs  # in a function
    assert ("vivae_gym.env", "vivae_gym.faces") in pairs  # a relative import
    assert ("hyper_trainers.gp.individual", "hyper_trainers.gp.tree") in pairs  # package import


def test_no_import_cycles(graph):
    assert cycles(graph) == []


def test_the_cycle_finder_finds_cycles():
    a_b = [Edge("a", "b", 1, ()), Edge("b", "c", 1, ()), Edge("c", "a", 1, ())]
    assert cycles(a_b) == [["a", "b", "c"]]
    assert cycles(a_b[:2]) == []


def test_no_private_names_across_modules(graph):
    leaks = [f"{where(e)}: {', '.join(e.private)}" for e in graph if e.private]
    assert leaks == []


def test_imports_point_down_the_layers(graph):
    upward = []
    for edge in graph:
        source, target = layer_of(edge.source), layer_of(edge.target)
        if source is None or not edge.target.startswith("hyper_trainers"):
            continue
        if target is None:
            upward.append(f"{where(edge)}: import from the package root")
        elif target[1] != source[1] and target[0] >= source[0]:
            upward.append(f"{where(edge)}: layer {source[1]} may not import {target[1]}")
    assert upward == []


def test_vivae_gym_only_through_gymnasium(graph):
    direct = [
        where(e)
        for e in graph
        if e.target.startswith("vivae_gym")
        and e.source.startswith("hyper_trainers")
        and layer_of(e.source) is not None
        and layer_of(e.source)[1] not in MAY_IMPORT_VIVAE
    ]
    assert direct == []
    assert not [
        where(e)
        for e in graph
        if e.source.startswith("vivae_gym.") and e.target.startswith("hyper_trainers")
    ]


def test_each_evaluator_stands_apart(graph):
    evaluators = {f"{EVALUATORS}.{name}": name for name in EVALUATOR_MODULES}
    assert set(evaluators) <= set(modules())
    crossing = [
        where(e)
        for e in graph
        if e.target in evaluators
        and e.source in evaluators
        and evaluators[e.target] not in COMPOSED.get(evaluators[e.source], ())
    ]
    assert crossing == []


def test_no_module_names_vivae_gym_to_import_it_by_name():
    # importlib.import_module("vivae_gym") is an edge the graph cannot see: below the layers
    # that may import vivae_gym, not even the name may appear as a string (bare ViVAE ids go
    # through the declared env families, hyper_trainers.core.traits.family_module)
    offenders = []
    for name, path in modules().items():
        layer = layer_of(name)
        if layer is None or layer[1] in MAY_IMPORT_VIVAE:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                if node.value.split(".")[0] == "vivae_gym":
                    offenders.append(f"{name} (line {node.lineno}): {node.value!r}")
    assert offenders == []


def vivae_layer(module: str) -> int:
    """The layer of a vivae_gym module (the package root's for the root)."""
    parts = module.split(".")
    top = parts[1] if len(parts) > 1 else ""
    for level, names in enumerate(VIVAE_LAYERS):
        if top in names:
            return level
    raise AssertionError(f"{module}: not in any layer of tests/test_architecture.py's VIVAE_LAYERS")


def absolute_imports(path: Path) -> list[tuple[str, int]]:
    """The modules an absolute import in ``path`` names (``import a.b``, ``from a.b import c``),
    with their lines: what a check of third-party imports reads."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found += [(alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and not node.level:
            found.append((node.module or "", node.lineno))
    return found


def within(name: str, packages) -> bool:
    return any(name == p or name.startswith(p + ".") for p in packages)


def test_vivae_gym_imports_point_down_its_layers(graph):
    upward = [
        f"{where(e)}: layer {vivae_layer(e.source)} may not import layer {vivae_layer(e.target)}"
        for e in graph
        if e.source.startswith("vivae_gym")
        and e.target.startswith("vivae_gym")
        and vivae_layer(e.target) > vivae_layer(e.source)
    ]
    assert upward == []


def test_the_scenario_layer_is_pure_data(graph):
    # Scenarios are read-only data every env shares: nothing of the world, the simulation or
    # the faces, and neither physics, drawing nor compiled code.
    ours = [
        where(e)
        for e in graph
        if within(e.source, ["vivae_gym.scenario"]) and not within(e.target, ["vivae_gym.scenario"])
    ]
    assert ours == []
    foreign = ("pymunk", "pygame", "numba", "gymnasium", "pettingzoo")
    theirs = [
        f"{name} (line {line}) imports {imported}"
        for name, path in modules().items()
        if within(name, ["vivae_gym.scenario"])
        for imported, line in absolute_imports(path)
        if within(imported, foreign)
    ]
    assert theirs == []


def test_the_simulation_never_imports_pygame():
    offenders = [
        f"{name} (line {line})"
        for name, path in modules().items()
        if name.startswith("vivae_gym") and name not in DRAWING
        for imported, line in absolute_imports(path)
        if within(imported, ["pygame"])
    ]
    assert offenders == []


def test_only_chipmunk_reads_chipmunk():
    # What is read of chipmunk beyond pymunk's API stays in vivae_gym.chipmunk, which checks it
    # against the pymunk it runs on.
    offenders = []
    for name, path in modules().items():
        if not name.startswith("vivae_gym") or name == "vivae_gym.chipmunk":
            continue
        offenders += [
            f"{name} (line {line}) imports {imported}"
            for imported, line in absolute_imports(path)
            if within(imported, CHIPMUNK_IMPORTS)
        ]
        offenders += [
            f"{name} (line {node.lineno}) reads .{node.attr}"
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
            if isinstance(node, ast.Attribute) and node.attr in CHIPMUNK_HANDLES
        ]
    assert offenders == []


def long_functions(path: Path, name: str) -> list[str]:
    """Functions (methods and nested ones included) of more than MAX_FUNCTION_LINES lines, from
    their ``def`` to their last line."""
    found = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                length = child.end_lineno - child.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    found.append(
                        f"{name}.{prefix}{child.name} (line {child.lineno}): {length} lines"
                    )
                visit(child, f"{prefix}{child.name}.")
            elif isinstance(child, ast.ClassDef):
                visit(child, f"{prefix}{child.name}.")
            else:
                visit(child, prefix)

    visit(ast.parse(path.read_text(encoding="utf-8")), "")
    return found


def test_no_function_is_longer_than_eighty_lines():
    found = [
        f
        for name, path in modules().items()
        if within(name, LONG_FUNCTION_PACKAGES)
        for f in long_functions(path, name)
    ]
    assert found == []


def test_the_long_function_finder_finds_them(tmp_path):
    def method(lines: int) -> str:  # a method of ``lines`` lines, its def included
        return "    def f(self):\n" + "        pass\n" * (lines - 1)

    source = tmp_path / "m.py"
    source.write_text("class C:\n" + method(MAX_FUNCTION_LINES))
    assert long_functions(source, "m") == []
    source.write_text("class C:\n" + method(MAX_FUNCTION_LINES + 1))
    assert long_functions(source, "m") == [f"m.C.f (line 2): {MAX_FUNCTION_LINES + 1} lines"]
