"""The import graph of the project's packages, from the source alone (stdlib ast).

    python scripts/import_graph.py            # package graph, module cycles, torch importers

Every import counts, also those inside functions: a lazy import still ties two modules
together. Exits 1 when a module-level cycle exists or torch is imported outside
model/training/.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("motion", "pose2d", "model", "service")
TORCH_HOME = "model.training"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            found[module_name(path)] = path
    return found


def imports_of(name: str, path: Path) -> set[str]:
    """Every module name `path` imports (absolute, relative ones resolved)."""
    tree = ast.parse(path.read_text(), str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            out.add(base)
            # `from pkg import mod` imports the submodule pkg.mod when there is one.
            out.update(f"{base}.{alias.name}" for alias in node.names)
    return out


def graph() -> dict[str, set[str]]:
    """{module: the project modules it imports}."""
    known = modules()
    edges = {}
    for name, path in known.items():
        edges[name] = {m for m in imports_of(name, path) if m in known and m != name}
    return edges


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), each sorted."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges[v]):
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
                out.append(sorted(component))

    sys.setrecursionlimit(10_000)
    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def torch_importers() -> list[str]:
    return sorted(
        name
        for name, path in modules().items()
        if any(m == "torch" or m.startswith("torch.") for m in imports_of(name, path))
    )


def package_of(name: str) -> str:
    """The package a module belongs to, one level below the top (model.runtime, service.routers)."""
    parts = name.split(".")
    return ".".join(parts[:2]) if len(parts) > 2 or (ROOT / Path(*parts)).is_dir() else parts[0]


def package_graph(edges: dict[str, set[str]]) -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    for a, targets in edges.items():
        pa = package_of(a)
        out.setdefault(pa, set())
        out[pa].update(pb for pb in map(package_of, targets) if pb != pa)
    return out


def main() -> int:
    edges = graph()
    print("package imports:")
    for package, targets in sorted(package_graph(edges).items()):
        print(f"  {package:<16} -> {', '.join(sorted(targets)) or '-'}")
    found = cycles(edges)
    print(f"module cycles: {len(found)}")
    for component in found:
        print("  " + " <-> ".join(component))
    torch = torch_importers()
    print("modules importing torch:")
    for name in torch:
        print(f"  {name}")
    outside = [m for m in torch if m != TORCH_HOME and not m.startswith(TORCH_HOME + ".")]
    if outside:
        print(f"torch outside {TORCH_HOME}: {', '.join(outside)}")
    return 1 if found or outside else 0


if __name__ == "__main__":
    sys.exit(main())
