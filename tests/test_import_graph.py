"""The afst_rl subpackages (and top-level modules such as keys.py, episodes.py) import each other
without a cycle, so each floor can be read and tested with only the floors below it."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "afst_rl"
# Known edges that close a cycle, to be removed by their owners. Remove an entry once it is gone.
KNOWN_BACK_EDGES = {
    # envs/gym_env.py render() draws its figure with evaluation.render (which only needs sim and
    # world); the drawing belongs below envs.
    ("envs", "evaluation"),
}


def _unit(path: Path) -> str:
    """The subpackage or top-level module a file belongs to (afst_rl/training/ppo.py -> training)."""
    return path.relative_to(PACKAGE).parts[0].removesuffix(".py")


def import_graph() -> dict[str, set[str]]:
    """unit -> units it imports (at module level or inside functions)."""
    graph: dict[str, set[str]] = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        if path == PACKAGE / "__init__.py":
            continue
        unit = _unit(path)
        deps = graph.setdefault(unit, set())
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                modules = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                modules = [node.module]
                if node.module == "afst_rl":  # from afst_rl import keys
                    modules = [f"afst_rl.{alias.name}" for alias in node.names]
            else:
                continue
            for module in modules:
                parts = module.split(".")
                if parts[0] == "afst_rl" and len(parts) > 1 and parts[1] != unit:
                    deps.add(parts[1])
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle [a, b, ..., a] of ``graph``, or None when it is acyclic (depth-first search)."""
    state: dict[str, str] = {}  # "open" while on the DFS stack, "done" after

    def visit(node: str, stack: list[str]) -> list[str] | None:
        state[node] = "open"
        for dep in sorted(graph.get(node, ())):
            if state.get(dep) == "open":
                return stack[stack.index(dep) :] + [dep]
            if dep not in state and (cycle := visit(dep, [*stack, dep])):
                return cycle
        state[node] = "done"
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node, [node])):
            return cycle
    return None


def test_find_cycle_on_small_graphs():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


def test_subpackages_import_without_cycles():
    graph = import_graph()
    for unit, dep in KNOWN_BACK_EDGES:
        graph[unit].discard(dep)
    assert {"training", "evaluation", "episodes", "envs"} <= graph.keys()
    assert find_cycle(graph) is None, f"import cycle: {' -> '.join(find_cycle(graph))}"
    # the episode runner sits below both of its users
    assert "evaluation" not in graph["training"] and "training" not in graph["episodes"]
