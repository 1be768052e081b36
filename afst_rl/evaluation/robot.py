"""``afst-eval backend=robot``: a method through the robot's closed loop (:mod:`afst_rl.robot`)
on each scenario, as result rows (Table II's columns plus the loop's, and the collision rate
with people where a scenario has them) and trajectory figures (with the people's paths).

    afst-eval backend=robot method=afst scenarios=[scatter1,scatter2,box_spiral,box_zigzag] episodes=100
    afst-eval backend=robot robot.faults.preset=off robot.faults.latency=0.1
"""

from __future__ import annotations

from pathlib import Path

from afst_rl.robot import ROBOT_METHODS, RobotConfig, robot_config

# result columns the robot backend adds to Table II's
ROBOT_COLUMNS = ("planning_ms_per_decision", "compute_ms_per_decision", "late_rate")
ROBOT_METRICS = (
    ("planning_ms_per_decision", "Planning time [ms/decision]", "{:.2f}"),
    ("compute_ms_per_decision", "Compute time for the deadline [ms/decision]", "{:.2f}"),
    ("late_rate", "Late decisions", "{:.3f}"),
)


def robot_settings(cfg) -> RobotConfig:
    """The RobotConfig of an afst-eval config (``robot.*``, ``mode``, ``max_sim_time``,
    ``max_decisions``); a ValueError naming the bad setting otherwise. The robot backend runs
    the deterministic policy in fp32 or fp64."""
    from omegaconf import OmegaConf

    if str(cfg.method) not in ROBOT_METHODS:
        raise ValueError(
            f"backend=robot runs the methods {list(ROBOT_METHODS)}, not method={cfg.method} "
            "(sddqn's decision is an argmax over 45 Q values, which the Planner does not run)"
        )
    if cfg.get("sample", False):
        raise ValueError("backend=robot runs the policy mean (as a robot does): set sample=false")
    if str(cfg.get("precision", "fp64")) not in ("fp32", "fp64"):
        raise ValueError(
            "backend=robot runs the Planner's network in fp32 (a robot's) or fp64 (the same "
            f"decisions on every CPU), not precision={cfg.get('precision')}"
        )
    settings = OmegaConf.to_container(cfg.get("robot") or {}, resolve=True)
    return robot_config(settings, str(cfg.mode), cfg.get("max_sim_time"), cfg.get("max_decisions"))


def evaluate_robot(
    cfg,
    scenarios: list,
    name: str,
    figures: list[Path] | None = None,
    episodes: list[dict] | None = None,
) -> list[dict]:
    """Run cfg.method through the robot loop on each of ``scenarios`` (built Scenario objects);
    rows of Table II's columns plus :data:`ROBOT_COLUMNS` under the policy's ``name``, figures
    and episode rows as afst-eval writes them."""
    import time

    from tqdm import tqdm

    from afst_rl.baselines.dwa import DWAConfig
    from afst_rl.episodes import episode_row, outcome_text
    from afst_rl.evaluation.render import arc_points, render_trajectory, save_png
    from afst_rl.robot import make_controllers, robot_metrics, run_robot_episodes

    config = robot_settings(cfg)
    checkpoint = None if str(cfg.method) == "dwa" else cfg.checkpoint
    make = make_controllers(
        str(cfg.method),
        checkpoint,
        DWAConfig(**dict(cfg.get("dwa") or {})),
        planner_kwargs={"max_duration": config.max_duration},  # robot.max_duration: one source
        laser=config.laser,
        precision=str(cfg.get("precision", "fp64")),
    )
    out_dir = Path(str(cfg.output_dir))
    rows = []
    for scenario in scenarios:
        bar = tqdm(total=int(cfg.episodes), desc=f"{name} {scenario.name} (robot)", unit="ep")
        t0 = time.perf_counter()
        summary = run_robot_episodes(
            scenario,
            make,
            config,
            int(cfg.episodes),
            seed=int(cfg.seed),
            num_envs=int(cfg.num_envs),
            collision_check=str(cfg.get("collision_check", "arc")),
            env_kwargs=None if cfg.get("crowd") is None else {"crowd": cfg.crowd},
            record_paths=int(cfg.figures),
            progress=lambda k, bar=bar: bar.update(k - bar.n),
        )
        bar.close()
        rows.append(
            {
                "method": name,
                "scenario": scenario.name,
                **summary.row(),  # with people_collision_rate where the scenario has people
                "wall_s": time.perf_counter() - t0,
                **robot_metrics(summary.records),
            }
        )
        if episodes is not None:
            episodes.extend(
                episode_row(name, scenario.name, r, int(cfg.seed)) for r in summary.records
            )
        for rec in summary.records[: int(cfg.figures)]:
            ep = scenario.episode(int(cfg.seed), rec.index)
            title = (
                f"{name} {scenario.name} #{rec.index} (robot): "
                f"{outcome_text(rec.arrived, rec.collided, rec.people_collided)}, "
                f"{rec.decisions} decisions, "
                f"{rec.sim_time:.1f} s"
            )
            img = render_trajectory(
                ep.grid_map,
                arc_points(rec.poses[:-1], rec.commands),
                rec.poses[rec.decision_ticks, :2],
                ep.start,
                ep.goal,
                collided=rec.collided,
                title=title,
                crowd=rec.crowd,
                people_hit=bool(rec.people_collided),
            )
            path = save_png(img, out_dir / "figures" / f"{scenario.name}_{rec.index:03d}.png")
            if figures is not None:
                figures.append(path)
    return rows
