"""afst-eval: evaluate a method on scenarios with fixed seeds; print and write Table II."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import torch

from afst_rl.training.cli import CONF_DIR
from afst_rl.world.tasks import TASK_COLUMNS, load_tasks  # noqa: F401 - afst-eval's tasks=

EVAL_CONFIG = "afst_eval"  # name of conf/eval.yaml in Hydra's ConfigStore


def register_eval_config() -> str:
    """Store conf/eval.yaml, with DWA's settings as the structured config of
    :class:`~afst_rl.baselines.dwa.DWAConfig`, in Hydra's ConfigStore and return its name there.

    afst-eval composes it without a config folder on the search path: conf/ also holds
    afst-train's config groups (method/, preset/, ...), and with conf/ on the path Hydra reads
    ``method=dwa`` as a group override and fails ("Could not override 'method'").
    """
    from hydra.core.config_store import ConfigStore
    from omegaconf import OmegaConf

    from afst_rl.baselines.dwa import DWAConfig

    node = OmegaConf.load(CONF_DIR / "eval.yaml")
    # DWA's settings are its dataclass (one source of truth): typed, dwa.<field>= overrides
    # them, and an unknown field is refused by name when the config is composed
    node.dwa = OmegaConf.structured(DWAConfig)
    OmegaConf.set_readonly(node.dwa, False)  # a frozen dataclass; the command line overrides it
    ConfigStore.instance().store(name=EVAL_CONFIG, node=node)
    return EVAL_CONFIG


def compose_eval(overrides=()):
    """The afst-eval config with command-line style overrides (for scripts and tests)."""
    from hydra import compose, initialize

    name = register_eval_config()
    with initialize(version_base="1.3", config_path=None):
        return compose(name, overrides=list(overrides))


def _scenario(name: str, cfg):
    from afst_rl.world import make_scenario

    if name != "from_map":
        return make_scenario(name)
    start = None if cfg.start is None else list(cfg.start)
    goal = None if cfg.goal is None else list(cfg.goal)
    return make_scenario(
        name,
        map=None if cfg.map is None else str(cfg.map),
        resolution=cfg.resolution,
        tasks=None if not cfg.tasks else str(cfg.tasks),
        start=start,
        goal=goal,
    )


# Robots a learned policy is evaluated on at once, at least. Below 16 rows, the CPU's float32
# matrix kernels (oneDNN / MKL) take other code paths whose rounding differs in the last bit
# (~1e-7 in the action), and a navigation episode can amplify that into another outcome; from
# 16 rows on, each robot's action is the same bit for bit whatever the batch. Smaller batches
# are padded (tests/test_faults.py: results.csv is identical for num_envs = 100, 32 and 7).
MIN_POLICY_BATCH = 16


def batch_invariant(policy, min_batch: int = MIN_POLICY_BATCH):
    """``policy`` on batches padded (repeating the last robot) to at least ``min_batch`` robots,
    so that a robot's deterministic action does not depend on how many are evaluated together."""

    def padded(td):
        n = td.batch_size[0]
        if n >= min_batch:
            return policy(td)
        index = torch.cat([torch.arange(n), torch.full((min_batch - n,), n - 1)])
        return td.update(policy(td[index])[:n])

    return padded


BACKENDS = ("sim", "robot")  # afst-eval's backend=
BOOLEAN_KEYS = ("sample",)  # afst-eval's true/false settings (Hydra's true/false only)

# afst-eval's integer settings and their smallest valid value (None allowed: max_decisions)
INTEGER_KEYS = {"episodes": 1, "num_envs": 1, "figures": 0, "seed": 0, "max_decisions": 1}


def check_eval_settings(cfg) -> None:
    """A ValueError naming the first afst-eval setting of ``cfg`` that is out of range or of
    the wrong type: the integers of :data:`INTEGER_KEYS`, ``max_sim_time`` (null or seconds > 0),
    ``threads`` (>= 0), ``resolution`` (m/px > 0), ``precision`` and :data:`BOOLEAN_KEYS`."""
    from afst_rl.cpu import resolve_threads
    from afst_rl.envs.navigation import _seconds
    from afst_rl.modules.precision import check_precision

    for key, low in INTEGER_KEYS.items():
        value = cfg.get(key)
        if key == "max_decisions" and value is None:
            continue
        if not (isinstance(value, int) and not isinstance(value, bool) and value >= low):
            kind = "a non-negative" if low == 0 else "a positive"
            raise ValueError(f"{key} must be {kind} integer, got {value!r}")
    for key in BOOLEAN_KEYS:
        value = cfg.get(key)
        if not isinstance(value, bool):
            raise ValueError(
                f"{key} must be true or false, got {value!r} (a {type(value).__name__}); "
                f"write {key}=true or {key}=false, unquoted"
            )
    label = cfg.get("label")
    if label is not None and not (
        isinstance(label, str) and label.strip() and label.isprintable() and "|" not in label
    ):
        raise ValueError(
            f"label must be a non-empty name without '|' (it names the policy in the tables), "
            f"got {label!r}; write e.g. label=afst-general (quote a number: label='7'), or "
            f"leave it out"
        )
    if label is not None and ("/" in label or "\\" in label or label.startswith(".")):
        raise ValueError(
            f"label must be a name, not a path: it names the default output folder "
            f"outputs/eval/<label>, so it may not contain '/' or '\\' nor start with '.', got "
            f"{label!r}; write e.g. label=afst-general, and choose the folder with output_dir="
        )
    if cfg.get("max_sim_time") is not None:
        _seconds(cfg.get("max_sim_time"))
    if cfg.get("threads") is not None:  # null: automatic, as 0
        resolve_threads(cfg.get("threads"))
    resolution = cfg.get("resolution")
    if (
        isinstance(resolution, bool)
        or not isinstance(resolution, int | float)
        or not (math.isfinite(resolution) and resolution > 0)
    ):
        raise ValueError(f"resolution must be a positive number of m/px, got {resolution!r}")
    check_precision(str(cfg.get("precision", "fp64")))
    from afst_rl.envs.navigation import COLLISION_CHECKS

    if cfg.get("collision_check", "arc") not in COLLISION_CHECKS:
        raise ValueError(
            f"collision_check must be one of {COLLISION_CHECKS}, got {cfg.get('collision_check')!r}"
        )
    if cfg.get("backend", "sim") not in BACKENDS:
        raise ValueError(
            f"backend must be one of {BACKENDS} (sim: the simulator's own observation and "
            f"steps; robot: the closed loop a robot runs, docs/robot.md), got {cfg.get('backend')!r}"
        )


def evaluate_method(
    cfg, figures: list[Path] | None = None, episodes: list[dict] | None = None
) -> list[dict]:
    """Run cfg.method on each scenario; returns result rows and writes the first
    ``cfg.figures`` trajectory figures of each scenario (their paths appended to ``figures``).
    ``episodes`` gets one :func:`~afst_rl.episodes.episode_row` per episode.

    Every scenario (name, map, tasks file) is built before any episode runs, so a bad one in
    ``scenarios=[sparse,nosuch]`` fails at once rather than after sparse's episodes."""
    from tqdm import tqdm

    from afst_rl import kernel_pin
    from afst_rl.cpu import configure_threads
    from afst_rl.envs import NavigationEnv
    from afst_rl.episodes import episode_row, outcome_text, run_episodes
    from afst_rl.evaluation.policies import make_policy
    from afst_rl.evaluation.render import render_episode, save_png
    from afst_rl.modules.precision import resolve_precision
    from afst_rl.training.factory import make_env

    check_eval_settings(cfg)
    names = [cfg.scenario] if cfg.scenario else list(cfg.scenarios)
    if not names:
        raise ValueError("no scenario to evaluate: set scenario=NAME or scenarios=[NAME,...]")
    scenarios = [_scenario(str(name), cfg) for name in names]
    configure_threads(int(cfg.get("threads") or 0), who="afst-eval")
    name = str(cfg.get("label") or cfg.method)  # the name in the rows, bars and titles
    precision = resolve_precision(str(cfg.get("precision", "fp64")), who="afst-eval")
    print(f"afst-eval: {kernel_pin.describe(precision)}", file=sys.stderr, flush=True)
    if cfg.get("backend", "sim") == "robot":
        from afst_rl.evaluation.robot import evaluate_robot

        return evaluate_robot(cfg, scenarios, name, figures, episodes)
    loaded = make_policy(
        str(cfg.method), cfg.checkpoint, precision=precision, **dict(cfg.get("dwa") or {})
    )
    out_dir = Path(str(cfg.output_dir))
    rows = []
    for scenario in scenarios:
        n = int(min(cfg.episodes, cfg.num_envs))
        # the env checks max_sim_time; max_decisions is checked above (GO-DWA's counts sub-goals)
        common = dict(
            num_envs=n, seed=int(cfg.seed), mode=str(cfg.mode), max_sim_time=cfg.get("max_sim_time")
        )
        if cfg.get("max_decisions") is not None:
            common["max_decisions"] = int(cfg.max_decisions)
        if cfg.get("collision_check", "arc") != "arc":
            common["collision_check"] = str(cfg.collision_check)
        if cfg.get("crowd") is not None:  # null: the scenario's own (8 in dynamic, else none)
            common["crowd"] = cfg.crowd  # a count or a mapping (CrowdSpec.of reads and checks it)
        if loaded.action is None:
            env = NavigationEnv(scenario, **common)
        else:
            env = make_env(scenario, action=loaded.action, track_return=False, **common)
        bar = tqdm(
            total=int(cfg.episodes),
            desc=f"{name} {scenario.name}",
            unit="ep",
            dynamic_ncols=True,
        )
        t0 = time.perf_counter()
        summary = run_episodes(
            env,
            loaded.policy if cfg.sample else batch_invariant(loaded.policy),
            int(cfg.episodes),
            deterministic=not cfg.sample,
            sample_seed=int(cfg.seed),
            record_paths=int(cfg.figures),
            progress=lambda k, bar=bar: bar.update(k - bar.n),
        )
        bar.close()
        wall = time.perf_counter() - t0
        # Table II's metrics, and people_collision_rate where the scenario has people
        rows.append({"method": name, "scenario": scenario.name, **summary.row(), "wall_s": wall})
        if episodes is not None:
            episodes.extend(
                episode_row(name, scenario.name, r, int(cfg.seed)) for r in summary.records
            )
        base = env.base_env if hasattr(env, "base_env") else env
        for rec in summary.records[: int(cfg.figures)]:
            if rec.poses is None or rec.commands is None:
                continue
            ep = scenario.episode(int(cfg.seed), rec.index)
            outcome = outcome_text(rec.arrived, rec.collided, rec.people_collided)
            title = f"{name} {scenario.name} #{rec.index}: {outcome}, {rec.decisions} decisions, {rec.sim_time:.1f} s"
            img = render_episode(
                ep,
                rec.poses,
                rec.commands,
                rec.collided,
                title,
                base.robot.radius,
                base.goal_radius,
                crowd=rec.crowd,
                people_hit=bool(rec.people_collided),
            )
            path = save_png(img, out_dir / "figures" / f"{scenario.name}_{rec.index:03d}.png")
            if figures is not None:
                figures.append(path)
    return rows


def main(argv: list[str] | None = None) -> int:
    import hydra
    from omegaconf import DictConfig

    from afst_rl.checkpoint import CheckpointError
    from afst_rl.episodes import EPISODE_COLUMNS
    from afst_rl.evaluation.tables import (
        COLUMNS,
        METRICS,
        average_note,
        markdown_table,
        paper_average,
        with_crowd,
        write_csv,
    )
    from afst_rl.world import MapError

    if not (CONF_DIR / "eval.yaml").is_file():
        print(
            f"error: {CONF_DIR / 'eval.yaml'} not found (install the project with pip install -e .)",
            file=sys.stderr,
        )
        return 2
    status = {"code": 0}
    args = list(sys.argv[1:] if argv is None else argv)
    if not any(a.startswith("-") for a in args):  # a job, not --help / --cfg / -m
        try:  # settings checked before Hydra makes the run folder: label=../x would escape
            check_eval_settings(compose_eval(args))
        except ValueError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        except Exception:  # noqa: BLE001 - a bad override: Hydra's own message follows
            pass

    @hydra.main(config_path=None, config_name=register_eval_config(), version_base="1.3")
    def _run(cfg: DictConfig) -> None:
        try:
            t0 = time.perf_counter()
            figures: list[Path] = []
            episodes: list[dict] = []
            rows = evaluate_method(cfg, figures, episodes)
        except (ValueError, CheckpointError, MapError, OSError) as err:
            print(f"error: {err}", file=sys.stderr)
            status["code"] = 2
            return
        out = Path(str(cfg.output_dir))
        robot = cfg.get("backend", "sim") == "robot"
        columns, metrics = COLUMNS, METRICS
        if robot:
            from afst_rl.evaluation.robot import ROBOT_COLUMNS, ROBOT_METRICS

            columns, metrics = COLUMNS + ROBOT_COLUMNS, METRICS + ROBOT_METRICS
        # people_collision_rate only where a scenario had people: crowd-free tables keep Table II's
        columns, metrics = with_crowd(rows, columns, metrics)
        write_csv(rows, out / "results.csv", columns)
        write_csv(episodes, out / "episodes.csv", EPISODE_COLUMNS)
        table = markdown_table(rows, metrics, paper_average(rows))
        table += average_note(rows)
        budget = "".join(
            f", {key}={cfg.get(key)}"
            for key in ("max_decisions", "max_sim_time")
            if cfg.get(key) is not None
        )
        if robot:
            faults = cfg.robot.faults
            budget += f", backend=robot (faults preset {faults.preset}, tick {cfg.robot.tick} s)"
        (out / "results.md").write_text(
            f"# {rows[0]['method']}: {cfg.episodes} episodes per scenario, seed {cfg.seed}, {cfg.mode}"
            f"{budget}\n\n" + table
        )
        print(table)
        total = time.perf_counter() - t0
        print(
            f"wrote {out / 'results.csv'}, {out / 'results.md'}, {out / 'episodes.csv'}"
            + (f" and {len(figures)} figures in {out / 'figures'}" if figures else " (no figures)")
            + f" ({total:.0f} s; "
            + ", ".join(f"{r['scenario']} {r['wall_s']:.0f} s" for r in rows)
            + ")"
        )
        if any(math.isnan(r["success_rate"]) for r in rows):
            status["code"] = 1

    if argv is not None:
        sys.argv = [sys.argv[0], *argv]
    _run()
    return status["code"]
