"""The package's layers depend one way, and heavy imports stay where they are used.

Layers, lowest first: ``interfaces`` <- ``control`` <- ``guidance`` <-
``mission`` <- ``app``; ``sim`` depends on ``interfaces`` only; ``boats``
never imports the simulator except in the modules that simulate a vehicle.
The foundation modules (``errors``, ``_types``, ``logutil``) depend on nothing
of the project.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Layer rank of each subpackage of hqp_caging; a module may import its own rank or lower.
RANK = {
    "errors": 0,
    "_types": 0,
    "logutil": 0,
    "_lazy": 0,
    "_jit": 0,
    "interfaces": 1,
    "control": 2,
    "guidance": 3,
    "mission": 4,
    "app": 5,
    "__main__": 6,
}
#: What the simulator may import besides itself.
SIM_ALLOWED = {"errors", "_types", "_lazy", "_jit", "logutil", "interfaces", "sim"}
#: boats modules that run a simulated vehicle (never on a boat).
BOATS_SIMULATING = {"boats.vehicle", "boats.vehicle_sim", "boats.rehearse", "boats.sim_driver"}


def _modules(package: str) -> Iterator[tuple[str, Path]]:
    for path in sorted((ROOT / package).rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        yield ".".join(parts), path


def _imports(path: Path, *, top_level_only: bool) -> set[str]:
    """Project modules imported by the file at ``path`` (every import, or module level only)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    found: set[str] = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.If) and top_level_only:
            # ``if TYPE_CHECKING:`` blocks do not run at import time
            continue
    return {m for m in found if m.split(".")[0] in ("hqp_caging", "boats")}


def _layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_every_module_has_a_layer() -> None:
    """Each hqp_caging subpackage is assigned a layer (a new one must be placed)."""
    layers = {_layer(m) for m, _ in _modules("hqp_caging")} - {""}
    assert layers <= set(RANK) | {"sim"}, layers - set(RANK)


def test_layers_depend_one_way() -> None:
    """No hqp_caging module imports a higher layer, not even inside a function."""
    known = {m for m, _ in _modules("hqp_caging")}
    bad: list[str] = []
    for module, path in _modules("hqp_caging"):
        own = _layer(module)
        if not own:
            continue
        for target in _imports(path, top_level_only=False):
            if target not in known and target.rsplit(".", 1)[0] in known:
                target = target.rsplit(".", 1)[0]  # ``from pkg import name``
            other = _layer(target)
            if not other or target not in known:
                continue
            if own == "sim":
                ok = other in SIM_ALLOWED
            elif other == "sim":
                ok = own in ("app", "__main__")
            else:
                ok = RANK[other] <= RANK[own]
            if not ok:
                bad.append(f"{module} -> {target}")
    assert not bad, "\n".join(bad)


def test_boats_never_import_the_simulator_on_a_boat() -> None:
    """Only the vehicle-simulating boats modules import hqp_caging.sim (at any depth)."""
    bad = [
        f"{module} -> {target}"
        for module, path in _modules("boats")
        if module not in BOATS_SIMULATING
        for target in _imports(path, top_level_only=False)
        if target.startswith(("hqp_caging.sim", "hqp_caging.app.runner"))
    ]
    assert not bad, "\n".join(bad)


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle() -> None:
    """The module-level import graph of hqp_caging and boats has no cycle."""
    mods = dict(_modules("hqp_caging")) | dict(_modules("boats"))
    graph: dict[str, set[str]] = {}
    for module, path in mods.items():
        targets = set()
        for t in _imports(path, top_level_only=True):
            while t and t not in mods:
                t = t.rpartition(".")[0]
            # a package imports its own submodules in __init__: not a cycle of layers
            if t and t != module and not t.startswith(module + "."):
                targets.add(t)
        graph[module] = targets
    # importing a submodule runs its package's __init__ first
    for module in mods:
        parent = module.rpartition(".")[0]
        if parent in mods:
            graph[module].add(parent)
    assert _cycles(graph) == []


def test_cycle_finder_finds_a_cycle() -> None:
    """The cycle finder itself reports a two-module cycle (so the test above can fail)."""
    assert _cycles({"a": {"b"}, "b": {"a"}, "c": {"a"}}) == [["a", "b"]]


def _loaded_after(statement: str) -> set[str]:
    code = f"import sys, json\n{statement}\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT
    ).stdout
    return set(json.loads(out))


HEAVY = ("qpsolvers", "daqp", "osqp", "proxsuite", "quadprog", "piqp", "clarabel", "casadi")


def _matching(mods: set[str], prefixes: tuple[str, ...]) -> list[str]:
    return sorted(m for m in mods if m.split(".")[0] in prefixes or m.startswith(prefixes))


@pytest.mark.parametrize(
    ("statement", "forbidden"),
    [
        ("import hqp_caging", (*HEAVY, "numba", "scipy", "matplotlib", "pydantic")),
        (
            "import hqp_caging.sim",
            (
                *HEAVY,
                "matplotlib",
                "pydantic",
                "hqp_caging.control",
                "hqp_caging.mission",
                "hqp_caging.app",
            ),
        ),
        ("import boats.node", ("numba", "hqp_caging.sim", "matplotlib")),
        # what the node loads when it writes its outputs at the end of a mission
        ("import hqp_caging.app.report, hqp_caging.app.mcaplog", ("numba", "hqp_caging.sim")),
        ("import hqp_caging.control.nsb", ("numba", "hqp_caging.sim", "matplotlib", *HEAVY)),
        # the HQP merger's options, read by the scenario schema
        ("import hqp_caging.control.hqp.speed", (*HEAVY, "numba", "scipy", "hqp_caging.sim")),
    ],
)
def test_imports_stay_light(statement: str, forbidden: tuple[str, ...]) -> None:
    """Importing a layer loads none of the heavy or higher modules it does not use."""
    assert _matching(_loaded_after(statement), forbidden) == []


def test_light_import_check_sees_heavy_modules() -> None:
    """The subprocess check does see a heavy module when one is loaded."""
    loaded = _loaded_after("import hqp_caging.control.hqp.backends.qpsolvers_backend")
    assert "qpsolvers" in _matching(loaded, HEAVY)
