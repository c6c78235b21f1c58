"""The package rules the code keeps: one package per concept with imports flowing one way, no
module over 500 lines, no private name used outside its module (twin/, all of it)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent / "twin"
# The layers, lowest first: a package may import only those before it (and itself).
LAYERS = ("twin.errors", "twin.units", "twin.progress", "twin.model", "twin.effects", "twin.sim", "twin.analysis",
          "twin.io", "twin.report", "twin.paper", "twin.rig", "twin.diagnosis", "twin.fleet", "twin.commands",
          "twin.perf", "twin.cli", "twin.__main__")
MAX_LINES = 500


def _modules():
    for f in sorted(ROOT.rglob("*.py")):
        name = ".".join(f.relative_to(ROOT.parent).with_suffix("").parts).removesuffix(".__init__")
        yield name, f, ast.parse(f.read_text())


def _package(module: str) -> str:
    parts = module.split(".")
    return ".".join(parts[:2])


def _imports(tree):
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("twin"):
            yield node.module, [a.name for a in node.names]
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("twin"):
                    yield a.name, []


def test_every_package_is_in_a_layer():
    packages = {_package(m) for m, _, _ in _modules()} - {"twin"}
    assert packages <= set(LAYERS), sorted(packages - set(LAYERS))


@pytest.mark.parametrize("module,path,tree", list(_modules()), ids=lambda x: x if isinstance(x, str) else "")
def test_imports_flow_one_way(module, path, tree):
    if module == "twin":
        return
    rank = LAYERS.index(_package(module))
    for target, _ in _imports(tree):
        if _package(target) == "twin":
            continue
        assert LAYERS.index(_package(target)) <= rank, f"{module} imports {target}, a higher layer"


def test_no_module_cycles():
    modules = {m for m, _, _ in _modules()}
    # "from twin.pkg import mod" imports the module twin.pkg.mod, not only the package
    graph = {m: {f"{t}.{n}" if f"{t}.{n}" in modules else t for t, names in _imports(tree) for n in (names or [""])}
             for m, _, tree in _modules()}
    state = {}

    def visit(m, path):
        state[m] = "open"
        for t in graph.get(m, ()):
            t = t if t in graph else t.rsplit(".", 1)[0]
            if state.get(t) == "open":
                raise AssertionError(" -> ".join(path + [t]))
            if t in graph and t not in state:
                visit(t, path + [t])
        state[m] = "done"

    for m in graph:
        if m not in state:
            visit(m, [m])


def test_no_module_over_500_lines():
    long = {str(p.relative_to(ROOT.parent)): n for _, p, _ in _modules()
            if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, long


def test_no_private_name_used_outside_its_module():
    used = [(m, t, n) for m, _, tree in _modules() for t, names in _imports(tree)
            for n in names if n.startswith("_") and not n.startswith("__")]
    assert not used, used
