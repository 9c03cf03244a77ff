"""The package's structure: no module reaches into another's private names, and the import
graph between modules has no cycle (data flows one way)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "filtered_ik"
MODULES = sorted(PACKAGE.rglob("*.py"))
OWN = {"self", "cls"}
#: Underscore names that are public API of the standard library.
STDLIB_PUBLIC = {("os", "_exit")}


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _resolve(module: str, is_package: bool, level: int, name: str | None) -> str:
    base = module.split(".")
    if not is_package:
        base = base[:-1]
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


@pytest.mark.slow
@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_private_names_of_other_modules(path):
    """``from x import _y`` and ``obj._y`` (obj not self/cls) are refused: a module's private
    names are its own business."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    bad = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            bad += [f"from {node.module} import {a.name}" for a in node.names if _private(a.name)]
        elif isinstance(node, ast.Attribute) and _private(node.attr):
            owner = node.value
            if isinstance(owner, ast.Name) and (owner.id in OWN or (owner.id, node.attr) in STDLIB_PUBLIC):
                continue
            if isinstance(owner, ast.Call) and isinstance(owner.func, ast.Name) and owner.func.id == "super":
                continue
            bad.append(f"line {node.lineno}: .{node.attr}")
    assert not bad, f"{path.name} reaches into private names: {bad}"


#: The documented layer order (docs/architecture.md), bottom first: a module may import
#: modules of its own unit (first name under filtered_ik) and of units in LOWER layers only.
#: In the first and the last layer, units may also import each other.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("version", "errors", "validation", "atomic", "linalg", "settings", "plugins", "resources"),
    ("robot",),
    ("tasks",),
    ("estimator",),
    ("limits",),
    ("controllers",),
    ("trajectories",),
    ("plant",),
    ("sim",),
    ("viz",),
    ("experiments",),
    ("servo",),
    ("cli", "__main__", "__init__"),
)


def _imports(path: Path, mod: str) -> list[tuple[str, int]]:
    """Every package module ``mod`` imports, anywhere in the file — top level, inside
    functions (late binds) and under ``if TYPE_CHECKING:`` — with its line."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out: list[tuple[str, int]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                target = _resolve(mod, path.name == "__init__.py", node.level, node.module)
            elif node.module and (node.module == "filtered_ik" or node.module.startswith("filtered_ik.")):
                target = node.module
            else:
                continue
            out += [(f"{target}.{alias.name}", node.lineno) for alias in node.names]
        elif isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names if a.name.split(".")[0] == "filtered_ik"]
    return out


def _import_graph() -> dict[str, set[str]]:
    """Module → the package modules it imports, every import counted (lazy ones included)."""
    names = {_module_name(p): p for p in MODULES}
    graph: dict[str, set[str]] = {}
    for mod, path in names.items():
        deps: set[str] = set()
        for target, _ in _imports(path, mod):
            while target and target not in names:  # a name inside a module: the module
                target = target.rpartition(".")[0]
            if target and target != mod:
                deps.add(target)
        graph[mod] = deps
    return graph


def _unit(mod: str) -> str:
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _layer(unit: str) -> int:
    for i, layer in enumerate(LAYERS):
        if unit in layer:
            return i
    raise AssertionError(f"unit {unit!r} is not in the documented layer order: add it to LAYERS and the docs")


def _upward(graph: dict[str, set[str]]) -> list[str]:
    bad = []
    for mod, deps in graph.items():
        u = _unit(mod)
        for dep in deps:
            v = _unit(dep)
            if u == v:
                continue
            lu, lv = _layer(u), _layer(v)
            lateral_ok = lu == lv and lu in (0, len(LAYERS) - 1)
            if lv > lu or (lv == lu and not lateral_ok):
                bad.append(f"{mod} → {dep}")
    return sorted(bad)


@pytest.mark.slow
def test_imports_follow_the_layer_order():
    """No upward (or sideways) arrow between units, counting every import of every module."""
    bad = _upward(_import_graph())
    assert not bad, "imports against the layer order: " + "; ".join(bad)


def test_the_layer_check_sees_a_planted_upward_import(tmp_path):
    graph = {"filtered_ik.robot.model": {"filtered_ik.tasks"}, "filtered_ik.tasks": set()}
    assert _upward(graph) == ["filtered_ik.robot.model → filtered_ik.tasks"]
    planted = tmp_path / "m.py"
    planted.write_text("def f():\n    from ..sim import log\nif TYPE_CHECKING:\n    import filtered_ik.cli\n")
    got = {t for t, _ in _imports(planted, "filtered_ik.robot.m")}
    assert "filtered_ik.sim.log" in got and "filtered_ik.cli" in got


@pytest.mark.slow
def test_import_graph_is_acyclic():
    graph = _import_graph()
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        stack.append(node)
        for dep in sorted(graph[node]):
            if state.get(dep) == 1:
                cycle = [*stack[stack.index(dep) :], dep]
                raise AssertionError("import cycle: " + " → ".join(cycle))
            if dep not in state:
                visit(dep)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)


@pytest.mark.slow
def test_the_checks_see_violations(tmp_path):
    """The private-name check is not vacuous: it flags a planted reach-in."""
    planted = "import x\nx._hidden = 1\nfrom y import _z\nself._ok = 2\n"
    tree = ast.parse(planted)
    flagged = [n for n in ast.walk(tree) if isinstance(n, ast.Attribute) and _private(n.attr)]
    flagged = [n for n in flagged if not (isinstance(n.value, ast.Name) and n.value.id in OWN)]
    imports = [
        a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) for a in n.names if _private(a.name)
    ]
    assert len(flagged) == 1 and imports == ["_z"]
    assert len(_import_graph()) == len(MODULES)


def test_the_package_namespace_is_lazy_and_complete():
    """``import filtered_ik`` loads none of the heavy dependencies (the CLI's start stays short
    and interruptible); every public name resolves, to the object its module defines."""
    import subprocess
    import sys

    code = (
        "import sys, filtered_ik as fi\n"
        "heavy = [m for m in ('numpy', 'pinocchio', 'numba', 'matplotlib') if m in sys.modules]\n"
        "print(heavy)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert r.stdout.strip() == "[]"
    import importlib

    import filtered_ik as fi

    homes = vars(fi)["_HOMES"]
    assert set(fi.__all__) == {*homes, "__version__"}
    for name, home in homes.items():
        assert getattr(fi, name) is getattr(importlib.import_module(home, "filtered_ik"), name)
    assert fi.servo.__name__ == "filtered_ik.servo"  # subpackages too
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = fi.nope
