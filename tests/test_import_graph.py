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


def module_graph() -> dict[str, set[str]]:
    """module -> afst_rl modules it imports, anywhere in the file (at module level, inside
    functions, under TYPE_CHECKING); a package counts as its ``__init__`` module."""
    root = PACKAGE.parent
    modules = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(root).with_suffix("").parts)
        modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        deps = graph.setdefault(name, set())
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                # "from afst_rl.world import tasks" imports the module afst_rl.world.tasks
                targets = [node.module, *(f"{node.module}.{a.name}" for a in node.names)]
            else:
                continue
            deps.update(t for t in targets if t in modules and t != name)
    return graph


def test_modules_import_without_cycles():
    """One level finer than the subpackages: no module imports one that imports it back (the
    collectors' names live in training/factory.py, so training/run.py no longer imports
    training/collect.py, which reads run's TrainConfig)."""
    graph = module_graph()
    assert {"afst_rl.training.run", "afst_rl.training.collect", "afst_rl.world.tasks"} <= set(graph)
    assert "afst_rl.training.collect" not in graph["afst_rl.training.run"]
    assert find_cycle(graph) is None, f"import cycle: {' -> '.join(find_cycle(graph))}"


def test_module_graph_sees_a_function_level_import(tmp_path, monkeypatch):
    """The graph counts an import inside a function (a cycle through one is still a cycle)."""
    pkg = tmp_path / "afst_rl"
    (pkg / "a").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a" / "__init__.py").write_text("")
    (pkg / "a" / "x.py").write_text("def f():\n    from afst_rl.a import y\n")
    (pkg / "a" / "y.py").write_text("from afst_rl.a.x import f\n")
    monkeypatch.setattr(__import__(__name__), "PACKAGE", pkg)
    graph = module_graph()
    assert graph["afst_rl.a.x"] == {"afst_rl.a", "afst_rl.a.y"}
    assert find_cycle(graph) is not None


def test_the_deploy_path_imports_no_trainer_collector_or_evaluation():
    """A robot needs the network, the action transform and the rasteriser: building a Planner
    from a checkpoint imports no trainer (PPO, SDDQN), no collector or loss of torchrl, no
    evaluation or baseline code (run in a fresh interpreter, so other tests' imports don't count)."""
    import subprocess
    import sys

    code = (
        "import sys; from afst_rl.deploy import Planner; "
        "Planner.from_checkpoint('checkpoints/afst.pt'); "
        "print(sorted(m for m in sys.modules if m.startswith(('afst_rl.training.', "
        "'afst_rl.evaluation', 'afst_rl.baselines', 'torchrl.collectors', 'torchrl.objectives'))))"
    )
    out = (
        subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            check=True,
            cwd=PACKAGE.parent,
        )
        .stdout.strip()
        .splitlines()[-1]
    )
    assert out == "[]", out
