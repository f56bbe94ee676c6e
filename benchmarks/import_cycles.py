"""Count hsmc's import cycles, every import statement counted (those inside functions too).

    python benchmarks/import_cycles.py [SRC]

``SRC`` is a source tree holding ``hsmc/`` (default ``src``; e.g. an old release unpacked
with ``git archive v0.2.0 src | tar -x -C /tmp/old``). Prints the modules in import cycles
(strongly connected components of the module graph) and the imports inside functions that
sit on a cycle (their target reaches the importing module again): the imports written
inside a function so that a cycle does not break at import time. Importing a submodule
from inside its own package is not counted as importing the package (Python has it
already). Exit 0 always: a count, not a test (``lint-imports`` is the check).
"""

from __future__ import annotations

import ast
import sys
from collections import defaultdict
from pathlib import Path


def modules(src: Path) -> dict[str, Path]:
    out = {}
    for path in sorted((src / "hsmc").rglob("*.py")):
        name = ".".join(path.relative_to(src).with_suffix("").parts)
        out[name.removesuffix(".__init__")] = path
    return out


def imports(mods: dict[str, Path]):
    """``(importer, imported, line, inside_function)`` for every hsmc import."""

    def resolve(name):
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    for mod, path in mods.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        parent = {c: n for n in ast.walk(tree) for c in ast.iter_child_nodes(n)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = pkg.split(".")
                    base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
                targets = [f"{base}.{a.name}" for a in node.names]
            else:
                continue
            inside, n = False, node
            while n in parent:
                n = parent[n]
                inside = inside or isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)
            for t in targets:
                r = resolve(t) if t.startswith("hsmc") else None
                if r and r != mod and not mod.startswith(r + "."):
                    yield mod, r, node.lineno, inside


def cycles(graph) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    sys.setrecursionlimit(10_000)

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while (w := stack.pop()) != v:
                on.discard(w)
                comp.append(w)
            on.discard(v)
            if comp:
                out.append(sorted([v, *comp]))

    for v in list(graph):
        if v not in index:
            visit(v)
    return out


def main(argv=None) -> None:
    src = Path((argv or sys.argv[1:] or ["src"])[0])
    mods = modules(src)
    edges = list(imports(mods))
    graph = defaultdict(set)
    for m in mods:
        graph[m]
    for a, b, _, _ in edges:
        graph[a].add(b)
    comps = cycles(graph)
    where = {m: i for i, c in enumerate(comps) for m in c}
    on_cycle = sorted(
        {
            (a, b, line)
            for a, b, line, inside in edges
            if inside and where.get(a, -1) == where.get(b, -2)
        }
    )
    inside = sum(1 for *_, i in edges if i)
    print(f"{src}: {len(mods)} modules, {len(edges)} hsmc imports ({inside} inside functions)")
    sizes = ", ".join(str(len(c)) for c in comps) or "none"
    print(f"modules in import cycles: {sum(map(len, comps))} ({sizes})")
    for c in comps:
        print("  cycle:", ", ".join(c))
    print(f"imports inside functions that sit on a cycle: {len(on_cycle)}")
    for a, b, line in on_cycle:
        print(f"  {a}:{line} -> {b}")


if __name__ == "__main__":
    main()
