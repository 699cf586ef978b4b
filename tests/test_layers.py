"""The package's layering, read off its imports: no import circles, and each layer imports only below.

Every `import` and `from ... import` of the package counts, at module level or inside a function
(a function-level import hides a circle from Python at load time, not from a reader). A module
that imports a package counts as importing its `__init__`; `from pkg import name` where `pkg.name`
is a module counts as importing that module.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "host"

# Bottom to top; a module may import its own layer's packages only where listed in SIDEWAYS.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("__init__", "errors"),
    ("params", "clock", "stream", "cli_numbers", "firmware_build"),
    ("timeline",),
    ("dummy", "robot"),
    ("arm",),
    ("session",),
    ("capture", "estimate", "hardware"),
    ("identify",),
    ("twin",),
    ("reproduce",),
    ("cli",),
    ("__main__",),
)
# estimate -> hardware: fit3d fits the dummy's shoulder chain as the CAD lays it out (hardware.layout,
# which imports only params)
SIDEWAYS: frozenset[tuple[str, str]] = frozenset({("estimate", "hardware")})


def _modules() -> dict[str, Path]:
    out = {}
    for p in (ROOT / "dummyarm").rglob("*.py"):
        parts = p.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = p
    return out


def _imports(modules: dict[str, Path]) -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        targets: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    origin = ".".join(base + ([node.module] if node.module else []))
                else:
                    origin = node.module or ""
                for a in node.names:
                    sub = f"{origin}.{a.name}"
                    targets.add(sub if sub in modules else origin)
        graph[name] = {t for t in targets if t in modules and t != name}
    return graph


def _layer(module: str) -> tuple[int, str]:
    top = module.split(".")[1] if "." in module else "__init__"
    for i, layer in enumerate(LAYERS):
        if top in layer:
            return i, top
    raise AssertionError(f"{module} belongs to no layer of tests/test_layers.py; add its package there")


def test_no_module_imports_one_that_imports_it_back() -> None:
    graph = _imports(_modules())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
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
                circles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    assert not circles, "import circles: " + "; ".join(" <-> ".join(c) for c in circles)


def test_each_layer_imports_only_the_layers_below() -> None:
    graph = _imports(_modules())
    wrong = []
    for module, targets in sorted(graph.items()):
        level, package = _layer(module)
        for target in sorted(targets):
            t_level, t_package = _layer(target)
            if t_package == package or t_level < level or (package, t_package) in SIDEWAYS:
                continue
            wrong.append(f"{module} -> {target}")
    assert not wrong, "imports against the layering:\n" + "\n".join(wrong)


def test_capture_and_estimate_do_not_import_each_other() -> None:
    graph = _imports(_modules())
    for a, b in (("capture", "estimate"), ("estimate", "capture")):
        crossing = [
            f"{m} -> {t}"
            for m, ts in graph.items()
            if m.startswith(f"dummyarm.{a}")
            for t in ts
            if t.startswith(f"dummyarm.{b}")
        ]
        assert not crossing, crossing
