"""Console entry points: afst-train, afst-eval (Hydra), afst-bench, afst-render, afst-demo,
afst-export."""

from __future__ import annotations

import argparse
import functools
import sys
from pathlib import Path

import numpy as np


def one_line_errors(entry):
    """A console entry point that reports bad input (a ValueError, a missing, truncated or
    foreign checkpoint, an unreadable file) as one ``error: ...`` line on stderr and exit
    status 2, as afst-train and afst-eval do, instead of a traceback."""

    @functools.wraps(entry)
    def run(*args, **kwargs):
        from afst_rl.checkpoint import CheckpointError

        try:
            return entry(*args, **kwargs)
        except (ValueError, CheckpointError, OSError) as err:
            print(f"error: {err}", file=sys.stderr)
            sys.exit(2)

    return run


def at_least(low: int):
    """An argparse ``type=`` for integers >= ``low``: argparse names the option on bad input."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < low:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}")
        return value

    return parse


@one_line_errors
def bench(argv: list[str] | None = None) -> None:
    """afst-bench: simulator decisions/s (resets included, and step-only) and reset cost, or
    with --train the real training loop's decisions/s and where its time goes."""
    p = argparse.ArgumentParser(prog="afst-bench", description=bench.__doc__)
    p.add_argument("--train", action="store_true", help="time afst-train's loop instead")
    p.add_argument("--epochs", type=int, default=5, help="timed training epochs (--train)")
    p.add_argument("--no-profile", action="store_true", help="skip the profiled run (--train)")
    p.add_argument("--sizes", type=int, nargs="+", default=[1, 16, 256], help="batch sizes N")
    p.add_argument("--seconds", type=float, default=3.0, help="wall time per size [s]")
    p.add_argument("--scenario", default="sparse")
    p.add_argument("--mode", default="mode1", choices=["mode1", "mode2"])
    p.add_argument(
        "--crowd",
        type=int,
        nargs="+",
        help="people (moving discs) per robot, one row each, e.g. --mode mode2 --sizes 256 "
        "--crowd 0 8 32 (default: the scenario's own, 0 for all but dynamic)",
    )
    p.add_argument("--threads", type=int, default=0, help="torch threads (0 = all cores)")
    p.add_argument("--json", action="store_true", help="one JSON object per result row")
    p.add_argument(
        "--precision",
        nargs="+",
        choices=["fp32", "bf16"],
        help="(--train) time these precisions, interleaved in one process, e.g. fp32 bf16",
    )
    p.add_argument("--rounds", type=int, default=2, help="interleaved rounds (--precision)")
    p.add_argument(
        "overrides", nargs="*", help="afst-train overrides for --train, e.g. preset=cpu seed=1"
    )
    a = p.parse_args(argv)
    if min(a.sizes) < 1 or not a.seconds > 0:
        p.error(f"--sizes must be >= 1 and --seconds > 0, got {a.sizes} and {a.seconds}")
    if a.overrides and not a.train:
        p.error(f"overrides {a.overrides} apply only with --train")
    if a.crowd and (a.train or min(a.crowd) < 0):
        p.error(f"--crowd takes people per robot >= 0 for the simulator bench, got {a.crowd}")
    if a.precision and not a.train:
        p.error("--precision applies only with --train (the simulator has no network)")
    if a.rounds < 1 or a.epochs < 1:
        p.error("--rounds and --epochs must be >= 1")
    if a.train:
        from afst_rl.training.bench import main as train_main

        overrides = [*a.overrides, f"threads={a.threads}", f"scenario={a.scenario}"]
        overrides.append(f"mode={a.mode}")
        train_main(
            overrides,
            a.epochs,
            profile=not a.no_profile,
            as_json=a.json,
            precisions=tuple(a.precision or ()),
            rounds=a.rounds,
        )
        return
    from afst_rl.cpu import configure_threads, describe_cpu
    from afst_rl.evaluation.bench import main

    configure_threads(a.threads, who="afst-bench")
    if not a.json:
        print(f"afst-bench: {describe_cpu()}")
    crowds = tuple(a.crowd) if a.crowd else (None,)
    main(tuple(a.sizes), a.seconds, a.scenario, a.mode, as_json=a.json, crowds=crowds)


def _scenario_from_args(a):
    from afst_rl.world import FromMap, GridMap, make_scenario

    if a.map:
        grid = GridMap.load(a.map, a.resolution)
        start = None if a.start is None else [float(v) for v in a.start]
        goal = None if a.goal is None else [float(v) for v in a.goal]
        return FromMap(grid, start=start, goal=goal)
    return make_scenario(a.scenario)


@one_line_errors
def render(argv: list[str] | None = None) -> None:
    """afst-render: PNG of a map with the robot's path, planning points, start and goal."""
    from afst_rl.envs import NavigationEnv

    p = argparse.ArgumentParser(prog="afst-render", description=render.__doc__)
    p.add_argument("--scenario", default="sparse")
    p.add_argument("--map", help="ROS map YAML or gray image (then scenario from_map)")
    p.add_argument("--resolution", type=float, default=0.05, help="[m/px] for a plain image map")
    p.add_argument("--start", nargs=3, help="x y yaw [m m rad] on --map")
    p.add_argument("--goal", nargs=2, help="x y [m] on --map")
    p.add_argument("--seed", type=at_least(0), default=0, help="episode seed (>= 0)")
    p.add_argument("--checkpoint", help="policy checkpoint (default: the scripted greedy policy)")
    p.add_argument("--out", default="outputs/render.png")
    a = p.parse_args(argv)
    scenario = _scenario_from_args(a)
    path, title = _record_and_draw(
        NavigationEnv(scenario, num_envs=1, seed=a.seed), _policy(a.checkpoint), a.out
    )
    print(f"{path}  {scenario.name} seed {a.seed}: {title}")


@one_line_errors
def demo(argv: list[str] | None = None) -> None:
    """afst-demo: one episode per scenario with a policy, written as trajectory figures."""
    from afst_rl.envs import NavigationEnv
    from afst_rl.world import PAPER_SCENARIOS

    p = argparse.ArgumentParser(prog="afst-demo", description=demo.__doc__)
    p.add_argument("--out", default="outputs/demo")
    p.add_argument("--seed", type=at_least(0), default=0, help="episode seed (>= 0)")
    p.add_argument("--checkpoint", help="policy checkpoint (default: the scripted greedy policy)")
    a = p.parse_args(argv)
    policy = _policy(a.checkpoint)
    for name in PAPER_SCENARIOS:
        path, title = _record_and_draw(
            NavigationEnv(name, num_envs=1, seed=a.seed), policy, Path(a.out) / f"{name}.png"
        )
        print(f"{path}  {name}: {title}")


def _policy(checkpoint: str | None):
    """Base-action policy of a checkpoint (deterministic mean), or the scripted greedy policy."""
    from afst_rl.evaluation.rollout import greedy_policy

    if not checkpoint:
        return greedy_policy
    from afst_rl.evaluation.policies import load_learned

    return load_learned(checkpoint).base_actions()


def _record_and_draw(env, policy, out) -> tuple[Path, str]:
    """Roll one episode of robot 0 and write its trajectory figure; returns (path, outcome text)."""
    from afst_rl.episodes import outcome_text
    from afst_rl.evaluation.render import render_episode, save_png
    from afst_rl.evaluation.rollout import record_episode

    traj = record_episode(env, policy)
    title = f"{outcome_text(traj.arrived, traj.collided)}, {traj.decisions} decisions, mean d {np.mean(traj.commands[:, 2]):.2f} s"
    img = render_episode(
        traj.episode,
        traj.poses,
        traj.commands,
        traj.collided,
        title,
        env.robot.radius,
        env.goal_radius,
        crowd=traj.crowd,
        people_hit=bool(traj.people_collided),
    )
    return save_png(img, out), title


def train() -> None:
    from afst_rl.training.cli import main

    sys.exit(main())


def evaluate() -> None:
    from afst_rl import kernel_pin

    kernel_pin.pin()  # before torch loads: the same episodes on every CPU (kernel_pin.py)
    from afst_rl.evaluation.cli import main

    sys.exit(main())


@one_line_errors
def export() -> None:
    """afst-export checkpoint=... format=onnx|torchscript out=...: the policy's decision as a graph."""
    from afst_rl.deploy.export import main

    sys.exit(main())


@one_line_errors
def scenarios(argv: list[str] | None = None) -> None:
    """afst-scenarios: shortest collision-free paths of the paper's scenarios (or any generated
    one) against its Table F, blocked straight lines, and a preview figure of a few episodes per scenario."""
    from afst_rl.world import PAPER_SCENARIOS, make_scenario
    from afst_rl.world.scenarios import SCENARIOS
    from afst_rl.world.survey import format_table, preview, survey

    generated = sorted(name for name in SCENARIOS if name != "from_map")
    p = argparse.ArgumentParser(prog="afst-scenarios", description=scenarios.__doc__)
    p.add_argument("--scenarios", nargs="+", default=list(PAPER_SCENARIOS), choices=generated)
    p.add_argument(
        "--seed", type=at_least(0), default=100000, help="episode seed (test set: 100000)"
    )
    p.add_argument("--episodes", type=int, default=500, help="first N episodes of the seed")
    p.add_argument("--preview", type=int, default=4, help="episodes per scenario in the figure")
    p.add_argument("--out", default="outputs/scenarios.png", help="preview PNG")
    a = p.parse_args(argv)
    if a.episodes < 1 or a.preview < 0:
        p.error("--episodes must be >= 1 and --preview >= 0")
    built = [make_scenario(name) for name in a.scenarios]
    print(
        f"afst-scenarios: seed {a.seed}, episodes 0-{a.episodes - 1}; shortest collision-free "
        f"path, 8-connected on the grid inflated by the robot radius {built[0].robot_radius} m"
    )
    print(format_table([survey(s, a.seed, a.episodes) for s in built]))
    if a.preview:
        print(preview(built, a.seed, a.preview, a.out))
