"""The layers' import rules, read from the source (``ast``), nothing imported.

* the library (``jpgpe/``) imports nothing from ``experiments/`` or ``benchmarks/``, has no
  module named for a figure and no ``FIGURES`` (the paper's setup is
  ``experiments/paper.py``);
* ``benchmarks/`` does not import ``experiments.lib`` (shared tables and records are
  ``tools/reporting.py``);
* the modules of ``experiments/`` import one another without a cycle (imports inside
  functions count).
"""
from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules(folder: str) -> dict[str, Path]:
    return {module_name(p): p for p in sorted((ROOT / folder).rglob("*.py"))}


def imported(path: Path) -> set[str]:
    """Every module name an import statement of ``path`` names, ``from a import b`` as both
    ``a`` and ``a.b`` (``b`` may be a module)."""
    package = module_name(path).split(".")
    if path.name != "__init__.py":
        package = package[:-1]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                head = ".".join(package[:len(package) - node.level + 1])
                base = f"{head}.{base}" if base else head
            out.add(base)
            out |= {f"{base}.{alias.name}" for alias in node.names}
    return out


def import_graph(folder: str) -> dict[str, set[str]]:
    """Module -> the modules of ``folder`` it imports (packages' ``__init__`` left out)."""
    mods = modules(folder)
    inside = {m for m, p in mods.items() if p.name != "__init__.py"}
    return {m: (imported(p) & inside) - {m} for m, p in mods.items() if m in inside}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` (its modules in order, the first repeated), or None."""
    state, stack = {}, []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for n in sorted(graph.get(m, ())):
            if state.get(n) == "open":
                return stack[stack.index(n):] + [n]
            if n not in state and (cycle := visit(n)):
                return cycle
        state[m] = "done"
        stack.pop()
        return None

    for m in sorted(graph):
        if m not in state and (cycle := visit(m)):
            return cycle
    return None


def _touches(names: set[str], prefix: str) -> set[str]:
    return {n for n in names if n == prefix or n.startswith(prefix + ".")}


def test_the_cycle_finder_finds_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_experiments_have_no_import_cycle():
    graph = import_graph("experiments")
    assert "experiments.studies.fig7_map" in graph  # the graph is read
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph))


def test_the_library_imports_no_experiment_or_benchmark():
    for name, path in modules("jpgpe").items():
        bad = _touches(imported(path), "experiments") | _touches(imported(path), "benchmarks")
        assert not bad, f"{name} imports {sorted(bad)}"


def test_the_library_has_no_figure_setup():
    for name, path in modules("jpgpe").items():
        assert not re.search(r"fig(ure)?_?\d", path.stem), f"{name} is named for a figure"
        assert not re.search(r"\bFIGURES\b", path.read_text()), f"{name} mentions FIGURES"


def test_benchmarks_do_not_import_experiment_helpers():
    for name, path in modules("benchmarks").items():
        bad = _touches(imported(path), "experiments.lib")
        assert not bad, f"{name} imports {sorted(bad)}"
