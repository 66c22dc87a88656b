"""The code's layering as a checked contract, read from the imports of every module.

Packages, from the top down (a package may import only from its own layer's package or from
lower layers, and the packages of one layer are independent of each other):

==========================================  ===============================================
``sb3_mdgps`` (its ``__init__``)            the front door: registers the envs, offers MDGPS
``sb3_mdgps.zoo``                           the rl-zoo-style runner: training, benchmark
``sb3_mdgps.evaluation``                    the harness (and open-loop recording), Table I
``sb3_mdgps.run_folder``                    a run folder's layout and its trained agent
``sb3_mdgps.agents``, ``.experiments``      the agent library; the Table II ablation
``sb3_mdgps.mdgps``                         the MDGPS algorithm
``sb3_mdgps.local``                         linear-Gaussian controllers, dynamics, LQR
``envs.superball``, ``envs.point_mass``,    the environments
``envs.control_suite``
``envs`` (its ``__init__``)                 their registration with gymnasium
==========================================  ===============================================

A *package* here is a direct child of ``envs`` or ``sb3_mdgps`` with everything under it
(``envs.superball.safety`` is part of ``envs.superball``).  No two packages and no two files
may import each other in a circle.

What counts as an import: every ``import`` and ``from ... import`` statement anywhere in a
module, including those deferred into a function and those under ``if TYPE_CHECKING:``: each
is a dependency a reader has to follow.  ``from package import name`` is an import of the
module ``package.name`` when there is one, else of ``package``.  Not counted: that Python
runs a package's ``__init__`` before any of its modules (``sb3_mdgps/__init__.py`` is the top
layer, though every ``sb3_mdgps.*`` import runs it first; it imports only ``envs`` eagerly).
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOPS = ("envs", "sb3_mdgps")

#: Layers from the top down; each a tuple of independent packages.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("sb3_mdgps",),
    ("sb3_mdgps.zoo",),
    ("sb3_mdgps.evaluation",),
    ("sb3_mdgps.run_folder",),
    ("sb3_mdgps.agents", "sb3_mdgps.experiments"),
    ("sb3_mdgps.mdgps",),
    ("sb3_mdgps.local",),
    ("envs.superball", "envs.point_mass", "envs.control_suite"),
    ("envs",),
)


def _modules() -> dict[str, tuple[Path, bool]]:
    """Every module of the two top packages: dotted name -> (file, is a package)."""
    mods = {}
    for top in TOPS:
        for path in sorted((ROOT / top).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            is_pkg = parts[-1] == "__init__"
            mods[".".join(parts[:-1] if is_pkg else parts)] = (path, is_pkg)
    return mods


MODULES = _modules()


def _targets(module: str, is_pkg: bool, node: ast.Import | ast.ImportFrom) -> Iterator[str]:
    """Dotted names ``node`` imports, as modules of ours where they are."""
    if isinstance(node, ast.Import):
        names = [alias.name for alias in node.names]
    else:
        if node.level:  # relative: from the package of this module, level - 1 up
            base = module.split(".") if is_pkg else module.split(".")[:-1]
            base = base[: len(base) - (node.level - 1)]
            source = ".".join(base + ([node.module] if node.module else []))
        else:
            source = node.module or ""
        names = [f"{source}.{a.name}" if f"{source}.{a.name}" in MODULES else source
                 for a in node.names]
    for name in names:
        while name and name not in MODULES:  # a name inside a module: that module
            name = name.rpartition(".")[0]
        if name and name != module:
            yield name


def _imports() -> dict[str, set[str]]:
    """Module -> the modules of ours it imports (anywhere in its file)."""
    graph = {}
    for module, (path, is_pkg) in MODULES.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        graph[module] = {
            target
            for node in ast.walk(tree)
            if isinstance(node, ast.Import | ast.ImportFrom)
            for target in _targets(module, is_pkg, node)
        }
    return graph


IMPORTS = _imports()


def package_of(module: str) -> str:
    """The package (layer member) a module belongs to: ``top.child``, or the top itself."""
    return ".".join(module.split(".")[:2])


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One circle of ``graph`` (its nodes in order, the first repeated last), or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)) is not None:
                return found
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)) is not None:
            return found
    return None


def _package_graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for module, targets in IMPORTS.items():
        here = package_of(module)
        graph.setdefault(here, set()).update(
            package_of(t) for t in targets if package_of(t) != here
        )
    return graph


def _where(source: str, target: str) -> list[str]:
    """The module imports that make package ``source`` import package ``target``."""
    return sorted(f"{m} -> {t}" for m, ts in IMPORTS.items() if package_of(m) == source
                  for t in ts if package_of(t) == target)


def test_the_checker_reads_the_imports():
    # it finds the modules, imports deferred into functions, and each module's package
    assert {"envs.superball.env", "sb3_mdgps.mdgps.mdgps", "sb3_mdgps.zoo.cli"} <= set(MODULES)
    assert "envs.superball.safety" in IMPORTS["envs.superball.env"]  # inside a method
    assert "sb3_mdgps.mdgps" in IMPORTS["sb3_mdgps"]  # in the module's __getattr__
    assert package_of("envs.superball.safety.check") == "envs.superball"


def test_no_file_imports_itself_in_a_circle():
    cycle = _cycle(IMPORTS)
    assert cycle is None, "files importing in a circle: " + " -> ".join(cycle)


def test_no_package_imports_itself_in_a_circle():
    cycle = _cycle(_package_graph())
    assert cycle is None, "packages importing in a circle: " + " -> ".join(cycle)


def test_every_package_has_a_layer():
    declared = [p for layer in LAYERS for p in layer]
    assert len(declared) == len(set(declared)), "a package is declared in two layers"
    found = {package_of(m) for m in MODULES}
    assert found == set(declared), (
        f"undeclared packages: {sorted(found - set(declared))}; "
        f"declared but missing: {sorted(set(declared) - found)}"
    )


@pytest.mark.parametrize("level", range(len(LAYERS)), ids=lambda i: "|".join(LAYERS[i]))
def test_a_layer_imports_only_from_the_layers_below(level):
    rank = {p: i for i, layer in enumerate(LAYERS) for p in layer}
    graph = _package_graph()
    wrong = {
        (source, target)
        for source in LAYERS[level]
        for target in graph.get(source, ())
        if rank[target] <= level  # above it, or beside it in the same layer
    }
    assert not wrong, "imports against the layering: " + "; ".join(
        f"{s} imports {t} ({', '.join(_where(s, t))})" for s, t in sorted(wrong)
    )
