"""The package's shape: no import circles, the core never imports the learning wing, and
``import inspectsdk`` loads none of the heavy optional libraries."""

import ast
import subprocess
import sys
from pathlib import Path

import inspectsdk

ROOT = Path(inspectsdk.__file__).parent


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def package_imports() -> dict[str, set[str]]:
    """module -> the inspectsdk modules it imports (at the top or inside functions)."""
    graph: dict[str, set[str]] = {}
    modules = {module_name(p) for p in ROOT.rglob("*.py")}
    for path in ROOT.rglob("*.py"):
        name = module_name(path)
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")
                    base = base[: len(base) - node.level + 1]
                    target = ".".join([*base, node.module] if node.module else base)
                else:
                    target = node.module or ""
                subs = [f"{target}.{a.name}" for a in node.names]
                # `from pkg import module` depends on that module, not on all of pkg
                candidates = [c for c in subs if c in modules] or [target]
            elif isinstance(node, ast.Import):
                candidates = [a.name for a in node.names]
            else:
                continue
            deps |= {c for c in candidates if c in modules and c != name}
        graph[name] = deps
    return graph


def test_no_import_circles():
    graph = package_imports()
    # a package's __init__ re-exports its modules: an edge into a package is an edge into
    # the modules it re-exports, so circles are checked between modules only
    packages = {m for m in graph if (ROOT.parent / m.replace(".", "/") / "__init__.py").exists()}

    def expand(dep: str) -> set[str]:
        if dep in packages:
            return {d for d in graph[dep] if d.startswith(dep + ".")} or {dep}
        return {dep}

    edges = {
        m: set().union(*(expand(d) for d in deps)) if deps else set() for m, deps in graph.items()
    }
    for pkg in packages:
        edges[pkg] = set()  # re-exports only
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for d in sorted(edges.get(m, ())):
            if state.get(d) == 1:
                raise AssertionError("import circle: " + " -> ".join([*path, m, d]))
            if d not in state:
                visit(d, [*path, m])
        state[m] = 2

    for m in sorted(edges):
        if m not in state:
            visit(m, [])


def test_the_core_never_imports_the_learning_wing():
    graph = package_imports()
    core = {m: deps for m, deps in graph.items() if not m.startswith("inspectsdk.rl")}
    offenders = {
        m: sorted(d for d in deps if d.startswith("inspectsdk.rl")) for m, deps in core.items()
    }
    # the top layer, the CLI, imports it for its `train` command
    offenders.pop("inspectsdk.cli.commands", None)
    assert not any(offenders.values()), offenders


def test_import_inspectsdk_loads_no_heavy_library():
    heavy = ("gymnasium", "torch", "stable_baselines3", "onnx", "pybullet", "pinocchio", "placo")
    code = f"import sys, inspectsdk; print(sorted(m for m in {heavy!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
