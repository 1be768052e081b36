"""What runs on the robot at each decision: scan + goal (robot frame) + odometry -> a command.

Every controller sees only what a robot has: the laser scan message, the goal in its own frame
and its pose from odometry / localisation (here the simulator's, i.e. perfect localisation).

- :class:`LearnedController`: a checkpoint's :class:`~afst_rl.deploy.Planner` (AFST, CAMDRL
  and the AFST ablations): the decision is the Planner's (v, omega, d).
- :class:`DWAController`: the DWA baseline on the Planner's observation (the local map built
  from the scan, the goal), one (v, omega, control_period) per decision.
- :class:`GoDWAController`: GO-DWA, the learned sub-goal network on the Planner's observation,
  then DWA towards that sub-goal (held fixed in the odometry frame) for up to ``steps`` control
  periods, or until within ``reach_radius`` of it, as :class:`~afst_rl.baselines.go_dwa.SubgoalEnv`
  does in the simulator. A robot decision here is one DWA command; the sub-goal network runs
  at the first of each sub-goal's commands.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Protocol

import numpy as np
import torch
from tensordict import TensorDict

from afst_rl import keys
from afst_rl.baselines.dwa import DWAConfig, DWAPolicy
from afst_rl.baselines.go_dwa import subgoal_from_raw
from afst_rl.checkpoint import CheckpointError, load_checkpoint
from afst_rl.deploy import Command, LaserScan, Planner
from afst_rl.deploy.policy import load_actor_mean, load_decision_net
from afst_rl.robot.config import LaserSpec
from afst_rl.sim import to_robot_frame, to_world_frame

ROBOT_METHODS = ("afst", "camdrl", "afst-elu", "afst-tp", "afst-egae", "afst-smdp", "dwa", "go_dwa")


class Controller(Protocol):
    """One robot's decision maker (stateful: reset at the start of every episode)."""

    def reset(self) -> None: ...

    def decide(self, scan: LaserScan, goal: np.ndarray, pose: np.ndarray) -> Command:
        """The command for this scan, goal (x forward, y left) [m] in the robot frame and
        odometry pose (x, y, theta) [m, m, rad]."""
        ...


class LearnedController:
    """A learned checkpoint's Planner: ``decide`` is ``planner.plan(scan, goal)``."""

    def __init__(self, planner: Planner) -> None:
        self.planner = planner

    def reset(self) -> None:
        pass

    def decide(self, scan: LaserScan, goal: np.ndarray, pose: np.ndarray) -> Command:
        return self.planner.plan(scan, goal)


def _dwa_step(dwa: DWAPolicy, local_map: np.ndarray, goal: np.ndarray, first: bool) -> Command:
    """One DWA command (batch of one robot) from a local map [1, 48, 48] and a robot-frame goal."""
    td = TensorDict(
        {
            keys.LOCAL_MAP: torch.from_numpy(local_map)[None],
            keys.GOAL: torch.as_tensor(goal, dtype=torch.float32).reshape(1, 2),
            keys.DECISIONS: torch.tensor([[0 if first else 1]]),
        },
        batch_size=[1],
    )
    v, w, d = (float(x) for x in dwa(td).get(keys.ACTION)[0])
    return Command(v, w, d)


class DWAController:
    """DWA on the local map the Planner builds from the scan (the Planner's network is unused).

    Args:
        planner: the scan front end (its observation). dwa: DWA's settings.
    """

    def __init__(self, planner: Planner, dwa: DWAConfig | None = None) -> None:
        self.planner, self.dwa = planner, DWAPolicy(dwa)
        self.first = True

    def reset(self) -> None:
        self.first = True  # DWA starts from rest (its window is centred on the last command)

    @torch.inference_mode()
    def decide(self, scan: LaserScan, goal: np.ndarray, pose: np.ndarray) -> Command:
        obs = self.planner.observe(scan, goal)
        command = _dwa_step(self.dwa, obs[keys.LOCAL_MAP], obs[keys.GOAL], self.first)
        self.first = False
        return command


class GoDWAController:
    """GO-DWA: a sub-goal from the learned network, DWA towards it (see the module docstring).

    Args:
        planner: the scan front end; its ``net`` is the sub-goal network ((local_map, goal) ->
            (loc, scale) of the raw 2-D action). dwa: DWA's settings.
        steps: DWA commands per sub-goal. Defaults to 5. max_radius: farthest sub-goal [m].
        reach_radius: a new sub-goal is chosen within this distance of the last [m].
    """

    def __init__(
        self,
        planner: Planner,
        dwa: DWAConfig | None = None,
        steps: int = 5,
        max_radius: float = 2.5,
        reach_radius: float = 0.2,
    ) -> None:
        self.planner, self.dwa = planner, DWAPolicy(dwa)
        self.steps, self.max_radius, self.reach_radius = steps, max_radius, reach_radius
        self.reset()

    def reset(self) -> None:
        self.first = True
        self.subgoal: torch.Tensor | None = None  # [1, 2] in the odometry frame [m]
        self.inner = 0  # DWA commands towards the current sub-goal

    @torch.inference_mode()
    def decide(self, scan: LaserScan, goal: np.ndarray, pose: np.ndarray) -> Command:
        obs = self.planner.observe(scan, goal)
        here = torch.as_tensor(np.asarray(pose, dtype=np.float32)).reshape(1, 3)
        near = (
            self.subgoal is not None
            and float(torch.linalg.vector_norm(here[0, :2] - self.subgoal[0])) < self.reach_radius
        )
        if self.subgoal is None or self.inner >= self.steps or near:
            local_map = torch.from_numpy(obs[keys.LOCAL_MAP])[None]
            loc = self.planner.net(local_map, torch.from_numpy(obs[keys.GOAL])[None])[0]
            self.subgoal = to_world_frame(subgoal_from_raw(loc, self.max_radius), here)
            self.inner = 0
        target = to_robot_frame(self.subgoal, here)[0].numpy()
        command = _dwa_step(self.dwa, obs[keys.LOCAL_MAP], target, self.first)
        self.first, self.inner = False, self.inner + 1
        return command


def _checkpoint_method(path: str | Path) -> tuple[str, dict]:
    config = load_checkpoint(path).get("config") or {}
    ablation = config.get("ablation", "none")
    return config.get("method", "?") + ("" if ablation == "none" else f"-{ablation}"), config


def make_controllers(
    method: str,
    checkpoint: str | Path | None = None,
    dwa: DWAConfig | None = None,
    planner_kwargs: dict | None = None,
    laser: LaserSpec | None = None,
    precision: str = "fp32",
) -> Callable[[], Controller]:
    """A factory of fresh controllers (one per robot) for ``method``; the network and the
    scan front end are loaded once and shared (they hold no per-robot state).

    Args:
        method: one of :data:`ROBOT_METHODS`. checkpoint: the learned methods' checkpoint.
        dwa: DWA's settings (dwa, go_dwa). planner_kwargs: the Planner's observation geometry
            (n_beams, fov, laser_range, robot_radius) and ``max_duration`` [s] (pass the loop's
            ``RobotConfig.max_duration``), defaults the simulator's.
        laser: the robot's laser, checked against what the Planner needs (its field of view
            and range); a ValueError naming ``robot.laser`` otherwise.
        precision: "fp32" (a robot's) or "fp64" (afst-eval's, the same decisions on every
            CPU: :mod:`afst_rl.modules.precision`) for the learned network.
    """
    from afst_rl.modules.precision import check_precision, set_precision

    check_precision(precision, ("fp32", "fp64"))
    kwargs = dict(planner_kwargs or {})
    if method not in ROBOT_METHODS:
        raise ValueError(
            f"method '{method}' has no robot controller; backend=robot runs {list(ROBOT_METHODS)} "
            "(sddqn's decision is an argmax over 45 Q values, which the Planner does not run)"
        )
    if laser is not None:
        check_laser(laser, Planner(lambda local_map, goal: None, **kwargs))
    if method == "dwa":
        planner = Planner(lambda local_map, goal: None, **kwargs)
        return lambda: DWAController(planner, dwa)
    if not checkpoint:
        raise ValueError(f"method '{method}' is learned: pass checkpoint=path/to/{method}.pt")
    found, _ = _checkpoint_method(checkpoint)
    if found != method:
        raise CheckpointError(
            f"checkpoint '{checkpoint}' holds a '{found}' policy, not '{method}'; pass the "
            "matching method= or checkpoint="
        )
    if method == "go_dwa":
        net, action = load_actor_mean(checkpoint, ("subgoal",))
        planner = Planner(set_precision(net, precision), **kwargs)
        return lambda: GoDWAController(
            planner, dwa, steps=action.subgoal_steps, max_radius=action.subgoal_radius
        )
    planner = Planner(set_precision(load_decision_net(checkpoint), precision), **kwargs)
    return lambda: LearnedController(planner)


def check_laser(laser: LaserSpec, planner: Planner) -> None:
    """A ValueError naming ``robot.laser`` unless the Planner can read this laser's scans (it
    covers the policy's field of view, reaches its laser range)."""
    scan = LaserScan(
        np.full(laser.beams, np.inf), laser.angle_min, laser.angle_increment, laser.range_max,
        laser.range_min,
    )  # fmt: skip
    try:
        planner.resample(scan)
    except ValueError as err:
        raise ValueError(
            f"robot.laser (fov_deg={laser.fov_deg}, beams={laser.beams}, range_max="
            f"{laser.range_max}) cannot feed the policy: {err}"
        ) from None
