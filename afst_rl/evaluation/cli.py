"""afst-eval: evaluate a method on scenarios with fixed seeds; print and write Table II."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

from afst_rl.training.cli import CONF_DIR

EVAL_CONFIG = "afst_eval"  # name of conf/eval.yaml in Hydra's ConfigStore


def register_eval_config() -> str:
    """Store conf/eval.yaml in Hydra's ConfigStore and return its name there.

    afst-eval composes it without a config folder on the search path: conf/ also holds
    afst-train's config groups (method/, preset/, ...), and with conf/ on the path Hydra reads
    ``method=dwa`` as a group override and fails ("Could not override 'method'").
    """
    from hydra.core.config_store import ConfigStore
    from omegaconf import OmegaConf

    node = OmegaConf.load(CONF_DIR / "eval.yaml")
    node.dwa = OmegaConf.load(CONF_DIR / "dwa.yaml")  # DWA defaults, overridable as dwa.<field>=
    ConfigStore.instance().store(name=EVAL_CONFIG, node=node)
    return EVAL_CONFIG


def compose_eval(overrides=()):
    """The afst-eval config with command-line style overrides (for scripts and tests)."""
    from hydra import compose, initialize

    name = register_eval_config()
    with initialize(version_base="1.3", config_path=None):
        return compose(name, overrides=list(overrides))


def _scenario(name: str, cfg):
    from afst_rl.world import FromMap, GridMap, make_scenario

    if name != "from_map":
        return make_scenario(name)
    if not cfg.map:
        raise ValueError(
            "scenario=from_map needs map=path/to/map.yaml (ROS map_server) or a gray image"
        )
    path = Path(str(cfg.map))
    grid = (
        GridMap.from_ros_yaml(path)
        if path.suffix in (".yaml", ".yml")
        else GridMap.from_image(path, cfg.resolution)
    )
    tasks = None
    if cfg.tasks:
        tasks = load_tasks(cfg.tasks)
    start = None if cfg.start is None else list(cfg.start)
    goal = None if cfg.goal is None else list(cfg.goal)
    return FromMap(grid, start=start, goal=goal, tasks=tasks)


def load_tasks(path) -> np.ndarray:
    """CSV with columns x, y, yaw, goal_x, goal_y (header required) -> float [K, 5]."""
    import csv

    path = Path(str(path))
    if not path.is_file():
        raise ValueError(f"tasks file not found: '{path}'")
    with path.open() as f:
        rows = list(csv.DictReader(f))
    need = ["x", "y", "yaw", "goal_x", "goal_y"]
    if not rows or any(k not in rows[0] for k in need):
        raise ValueError(f"tasks file '{path}' must have a header with columns {need}")
    try:
        return np.array([[float(r[k]) for k in need] for r in rows])
    except ValueError as err:
        raise ValueError(f"tasks file '{path}': non-numeric value ({err})") from err


def evaluate_method(cfg) -> list[dict]:
    """Run cfg.method on each scenario; returns result rows (and writes figures)."""
    from tqdm import tqdm

    from afst_rl.cpu import configure_threads
    from afst_rl.envs import NavigationEnv
    from afst_rl.episodes import run_episodes
    from afst_rl.evaluation.policies import make_policy
    from afst_rl.evaluation.render import outcome_text, render_episode, save_png
    from afst_rl.training.factory import make_env

    configure_threads(int(cfg.get("threads") or 0), who="afst-eval")
    loaded = make_policy(str(cfg.method), cfg.checkpoint, **dict(cfg.get("dwa") or {}))
    names = [cfg.scenario] if cfg.scenario else list(cfg.scenarios)
    out_dir = Path(str(cfg.output_dir))
    rows = []
    for name in names:
        scenario = _scenario(str(name), cfg)
        n = int(min(cfg.episodes, cfg.num_envs))
        if loaded.action is None:
            env = NavigationEnv(scenario, num_envs=n, seed=int(cfg.seed), mode=str(cfg.mode))
        else:
            env = make_env(
                scenario,
                num_envs=n,
                seed=int(cfg.seed),
                mode=str(cfg.mode),
                action=loaded.action,
                track_return=False,
            )
        bar = tqdm(
            total=int(cfg.episodes),
            desc=f"{loaded.name} {scenario.name}",
            unit="ep",
            dynamic_ncols=True,
        )
        t0 = time.perf_counter()
        summary = run_episodes(
            env,
            loaded.policy,
            int(cfg.episodes),
            deterministic=not cfg.sample,
            sample_seed=int(cfg.seed),
            record_paths=int(cfg.figures),
            progress=lambda k, bar=bar: bar.update(k - bar.n),
        )
        bar.close()
        wall = time.perf_counter() - t0
        rows.append(
            {
                "method": loaded.name,
                "scenario": scenario.name,
                "episodes": summary.episodes,
                "success_rate": summary.success_rate,
                "reach_time": summary.reach_time,
                "trajectory_length": summary.trajectory_length,
                "decisions": summary.decisions,
                "planning_time": summary.planning_time,
                "collision_rate": summary.collision_rate,
                "timeout_rate": summary.timeout_rate,
                "wall_s": wall,
            }
        )
        base = env.base_env if hasattr(env, "base_env") else env
        for rec in summary.records[: int(cfg.figures)]:
            if rec.poses is None or rec.commands is None:
                continue
            ep = scenario.episode(int(cfg.seed), rec.index)
            title = f"{loaded.name} {scenario.name} #{rec.index}: {outcome_text(rec.arrived, rec.collided)}, {rec.decisions} decisions, {rec.sim_time:.1f} s"
            img = render_episode(
                ep,
                rec.poses,
                rec.commands,
                rec.collided,
                title,
                base.robot.radius,
                base.goal_radius,
            )
            save_png(img, out_dir / "figures" / f"{scenario.name}_{rec.index:03d}.png")
    return rows


def main(argv: list[str] | None = None) -> int:
    import hydra
    from omegaconf import DictConfig

    from afst_rl.evaluation.tables import markdown_table, write_csv
    from afst_rl.training.checkpoint import CheckpointError
    from afst_rl.world import MapError

    if not (CONF_DIR / "eval.yaml").is_file():
        print(
            f"error: {CONF_DIR / 'eval.yaml'} not found (install the project with pip install -e .)",
            file=sys.stderr,
        )
        return 2
    status = {"code": 0}

    @hydra.main(config_path=None, config_name=register_eval_config(), version_base="1.3")
    def _run(cfg: DictConfig) -> None:
        try:
            if not (isinstance(cfg.episodes, int) and cfg.episodes >= 1):
                raise ValueError(f"episodes must be a positive integer, got {cfg.episodes!r}")
            t0 = time.perf_counter()
            rows = evaluate_method(cfg)
        except (ValueError, CheckpointError, MapError, OSError) as err:
            print(f"error: {err}", file=sys.stderr)
            status["code"] = 2
            return
        out = Path(str(cfg.output_dir))
        write_csv(rows, out / "results.csv")
        table = markdown_table(rows)
        (out / "results.md").write_text(
            f"# {cfg.method}: {cfg.episodes} episodes per scenario, seed {cfg.seed}, {cfg.mode}\n\n"
            + table
        )
        print(table)
        total = time.perf_counter() - t0
        print(
            f"wrote {out / 'results.csv'}, {out / 'results.md'} and figures in {out / 'figures'} ({total:.0f} s; "
            + ", ".join(f"{r['scenario']} {r['wall_s']:.0f} s" for r in rows)
            + ")"
        )
        if any(math.isnan(r["success_rate"]) for r in rows):
            status["code"] = 1

    if argv is not None:
        sys.argv = [sys.argv[0], *argv]
    _run()
    return status["code"]
