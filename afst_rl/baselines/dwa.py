"""Dynamic Window Approach (Fox et al., 1997) with a fixed forward simulation time (paper Sec. V-B-2).

Each decision samples (v, omega) in the dynamic window around the last command, predicts every
sample as an exact arc for ``predict_time`` seconds, rejects the ones that come closer than
``robot_radius + safety_margin`` to an obstacle of the local map (its laser returns, and the
unknown shadows right ahead of the robot), scores the rest by heading, clearance, speed and goal
progress, and sends the best as the base action (v, omega, control_period). The policy sees only the egocentric local map and the relative goal,
never the global map. Vectorised over robots and samples; only the distance field of each local
map is computed in a loop (OpenCV, ~50 us per 48 x 48 map).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import torch
import torch.nn.functional as F
from tensordict import TensorDictBase

from afst_rl import keys
from afst_rl.sim.kinematics import arc_xy, wrap_angle
from afst_rl.sim.local_map import HIT, UNKNOWN

FAR = 1e3  # distance [m] reported where a local map has no laser return


@dataclass(frozen=True)
class DWAConfig:
    """Parameters of the DWA baseline (defaults: TurtleBot 2 limits of the paper, tuned weights).

    afst-eval takes them as ``dwa.<field>=value`` overrides (``afst-eval method=dwa
    dwa.predict_time=2.0``); this dataclass is afst-eval's structured config for them. Measured
    with the defaults (seed 100000, 200 episodes, Mode1, on the scenarios before issue 7's
    rebuild): success 0.97 on sparse and 0.97 on dense.

    Args:
        max_lin_vel: v_m, translational velocity limit [m/s]. Defaults to 0.6.
        max_ang_vel: omega_m, rotational velocity limit [rad/s]. Defaults to 0.9.
        max_lin_acc: translational acceleration limit [m/s^2]. Defaults to 1.0.
        max_ang_acc: rotational acceleration limit [rad/s^2]. Defaults to 2.0.
        v_samples: translational velocities sampled in the window. Defaults to 11.
        w_samples: rotational velocities sampled in the window. Defaults to 21.
        predict_time: fixed forward simulation time of every sample [s]. Defaults to 3.0 (paper).
        sim_dt: time step of the predicted trajectories [s]. Defaults to 0.1.
        control_period: how long each command is executed before replanning [s]; also the
            time over which the window reaches. Defaults to 0.4.
        robot_radius: disc radius [m]. Defaults to 0.17.
        safety_margin: extra clearance a predicted trajectory must keep [m]. Defaults to 0.08.
        heading_weight: weight of the heading score (end pose faces the goal). Defaults to 1.0.
        clearance_weight: weight of the clearance score. Defaults to 0.8.
        velocity_weight: weight of the speed score. Defaults to 2.0.
        distance_weight: weight of the goal-progress score. Defaults to 1.0.
        clearance_cap: clearance beyond which the clearance score saturates [m]. Defaults to 1.0.
        goal_tolerance: a prediction passing this close to the goal counts as reaching it [m].
            Defaults to 0.3 (the env's goal radius).
        map_extent: side of the local map [m]; its cell is map_extent / 48. Defaults to 6.0.
        stuck_velocity: a best sample slower than this [m/s] that also turns slower than
            max_ang_vel / 2, chosen while the robot is that slow, counts as stuck (a local
            minimum) and is replaced by the turn on the spot. Defaults to 0.02.
        shadow_range: unknown cells ahead of the robot closer than this count as obstacles [m]
            (see :func:`calc_obstacle_masks`); 0 keeps laser returns only. Defaults to 1.0.
        shadow_offset: a shadow cell stands for a return up to this much nearer [m].
            Defaults to 0.125 (one cell).
    """

    max_lin_vel: float = 0.6  # [m/s]
    max_ang_vel: float = 0.9  # [rad/s]
    max_lin_acc: float = 1.0  # [m/s^2]
    max_ang_acc: float = 2.0  # [rad/s^2]
    v_samples: int = 11
    w_samples: int = 21
    predict_time: float = 3.0  # [s]
    sim_dt: float = 0.1  # [s]
    control_period: float = 0.4  # [s]
    robot_radius: float = 0.17  # [m]
    safety_margin: float = 0.08  # [m]
    heading_weight: float = 1.0
    clearance_weight: float = 0.8
    velocity_weight: float = 2.0
    distance_weight: float = 1.0
    clearance_cap: float = 1.0  # [m]
    goal_tolerance: float = 0.3  # [m]
    map_extent: float = 6.0  # [m]
    stuck_velocity: float = 0.02  # [m/s]
    shadow_range: float = 1.0  # [m]
    shadow_offset: float = 0.125  # [m]

    def __post_init__(self) -> None:
        positive = (
            "max_lin_vel",
            "max_ang_vel",
            "max_lin_acc",
            "max_ang_acc",
            "predict_time",
            "sim_dt",
            "control_period",
            "robot_radius",
            "clearance_cap",
            "map_extent",
        )
        non_negative = (
            "safety_margin",
            "heading_weight",
            "clearance_weight",
            "velocity_weight",
            "distance_weight",
            "goal_tolerance",
            "stuck_velocity",
            "shadow_range",
            "shadow_offset",
        )
        for name in positive + non_negative:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"DWAConfig.{name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"DWAConfig.{name} must be finite, got {value!r}")
            if name in positive and not value > 0:
                raise ValueError(f"DWAConfig.{name} must be > 0, got {value!r}")
            if name in non_negative and value < 0:
                raise ValueError(f"DWAConfig.{name} must be >= 0, got {value!r}")
        for name in ("v_samples", "w_samples"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 2:
                raise ValueError(f"DWAConfig.{name} must be an integer >= 2, got {value!r}")
        if self.sim_dt > self.predict_time:
            raise ValueError(
                f"DWAConfig.sim_dt ({self.sim_dt} s) must not exceed predict_time ({self.predict_time} s)"
            )
        if self.clearance_cap <= self.safety_margin:
            raise ValueError(
                f"DWAConfig.clearance_cap ({self.clearance_cap} m) must exceed safety_margin ({self.safety_margin} m)"
            )
        weights = (
            self.heading_weight,
            self.clearance_weight,
            self.velocity_weight,
            self.distance_weight,
        )
        if sum(weights) <= 0:
            raise ValueError("DWAConfig: at least one of the score weights must be > 0")


def calc_dynamic_window(
    v: torch.Tensor, w: torch.Tensor, cfg: DWAConfig
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Velocities reachable within one control period, intersected with the limits.

    Args:
        v, w: [N] current (last commanded) velocities [m/s], [rad/s].

    Returns:
        (v_min, v_max, w_min, w_max), each [N]; v in [0, max_lin_vel], |w| <= max_ang_vel.
    """
    dv = cfg.max_lin_acc * cfg.control_period
    dw = cfg.max_ang_acc * cfg.control_period
    v_lo = (v - dv).clamp(0.0, cfg.max_lin_vel)
    v_hi = (v + dv).clamp(0.0, cfg.max_lin_vel)
    w_lo = (w - dw).clamp(-cfg.max_ang_vel, cfg.max_ang_vel)
    w_hi = (w + dw).clamp(-cfg.max_ang_vel, cfg.max_ang_vel)
    return v_lo, v_hi, w_lo, w_hi


def sample_window(
    window: tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor], cfg: DWAConfig
) -> tuple[torch.Tensor, torch.Tensor]:
    """Regular ``v_samples x w_samples`` grid over each window, ends included.

    Returns:
        (v, w), each [N, S] with S = v_samples * w_samples (v-major).
    """
    v_lo, v_hi, w_lo, w_hi = window
    u = torch.linspace(0.0, 1.0, cfg.v_samples, dtype=v_lo.dtype)
    s = torch.linspace(0.0, 1.0, cfg.w_samples, dtype=w_lo.dtype)
    v = v_lo[:, None] + (v_hi - v_lo)[:, None] * u[None, :]  # [N, Sv]
    w = w_lo[:, None] + (w_hi - w_lo)[:, None] * s[None, :]  # [N, Sw]
    n = v.shape[0]
    v = v[:, :, None].expand(n, cfg.v_samples, cfg.w_samples).reshape(n, -1)
    w = w[:, None, :].expand(n, cfg.v_samples, cfg.w_samples).reshape(n, -1)
    return v, w


def prediction_times(cfg: DWAConfig) -> torch.Tensor:
    """[T] times of the predicted trajectory points (sim_dt, 2 sim_dt, ..., predict_time) [s]."""
    steps = max(1, math.ceil(cfg.predict_time / cfg.sim_dt - 1e-9))
    t = torch.arange(1, steps + 1, dtype=torch.float32) * cfg.sim_dt
    t[-1] = cfg.predict_time
    return t.clamp(max=cfg.predict_time)


def predict_trajectories(v: torch.Tensor, w: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """Exact arcs from the robot (origin, heading +x) for every sample.

    Args:
        v, w: [N, S] sampled velocities. t: [T] times [s].

    Returns:
        [N, S, T, 2] positions (x forward, y left) in the robot frame [m].
    """
    n, s = v.shape
    origin = torch.zeros(n * s, 3, dtype=v.dtype)
    xy = arc_xy(origin, v.reshape(-1), w.reshape(-1), t[None, :].expand(n * s, -1))
    return xy.reshape(n, s, t.shape[0], 2)


def calc_obstacle_masks(
    local_map: torch.Tensor, cell: float, shadow_range: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Cells that tell of obstacles: laser returns (HIT) and shadows near the robot.

    Unknown space counts as free (behind the robot, beyond range, far shadows), except UNKNOWN
    cells ahead of the robot (inside the laser's field of view) within ``shadow_range``: they lie
    behind a return. Near the robot a return often has no HIT cell of its own (each 0.125 m cell
    looks up the one beam at its bearing, and few cells lie within 0.3 m), so an obstacle
    0.25 m ahead may show up only as its shadow.

    Args:
        local_map: [N, 1, H, W] levels. cell: cell size [m]. shadow_range: [m], 0 disables.

    Returns:
        (hit, shadow), each [N, H, W] bool.
    """
    level = local_map[:, 0]
    h, w = level.shape[-2:]
    forward = ((h - 1) / 2 - torch.arange(h, dtype=torch.float32))[:, None] * cell  # [H, 1]
    left = ((w - 1) / 2 - torch.arange(w, dtype=torch.float32))[None, :] * cell  # [1, W]
    near_front = (forward > 0) & (torch.hypot(forward, left) <= shadow_range)  # [H, W]
    shadow = ((level - UNKNOWN).abs() < 1e-3) & near_front.to(level.device)
    return level > HIT - 1e-3, shadow


def calc_distance_transform(mask: torch.Tensor, cell: float) -> np.ndarray:
    """Exact Euclidean distance of every cell centre to the nearest True cell [m].

    Args:
        mask: [N, H, W] bool. cell: cell size [m].

    Returns:
        float32 [N, H, W]; ``FAR`` where a map has no True cell.
    """
    free = (~mask).to(torch.uint8).cpu().numpy()  # 0 at obstacles
    out = np.full(free.shape, FAR, np.float32)
    for i in np.flatnonzero(~free.reshape(len(free), -1).all(1)):
        out[i] = cv2.distanceTransform(free[i], cv2.DIST_L2, cv2.DIST_MASK_PRECISE) * cell
    return out


def calc_distance_field(
    local_map: torch.Tensor, cell: float, shadow_range: float = 0.0, shadow_offset: float = 0.0
) -> torch.Tensor:
    """Distance of every cell centre to the nearest obstacle [m].

    Obstacles are the HIT cells and the shadow cells of :func:`calc_obstacle_masks`; a shadow
    cell says the return lies closer than it along its bearing, so its distance is reduced by
    ``shadow_offset`` (the distance to a point that much nearer, or less). A map without any
    obstacle reads ``FAR`` everywhere.

    Args:
        local_map: [N, 1, H, W] levels. cell: cell size [m]. shadow_range, shadow_offset: [m].

    Returns:
        [N, 1, H, W] float32 distances [m].
    """
    hit, shadow = calc_obstacle_masks(local_map, cell, shadow_range)
    out = calc_distance_transform(hit, cell)
    if shadow_range > 0:
        out = np.minimum(out, calc_distance_transform(shadow, cell) - shadow_offset)
    return torch.from_numpy(out).unsqueeze(1).to(local_map.device)


def lookup_distance(field: torch.Tensor, xy: torch.Tensor, cell: float) -> torch.Tensor:
    """Bilinear lookup of the distance field at robot-frame points.

    Args:
        field: [N, 1, H, W] distances [m]. xy: [N, P, 2] points (x forward, y left) [m].

    Returns:
        [N, P] distances [m]; points off the map read the nearest border cell.
    """
    h, w = field.shape[-2:]
    col = (w - 1) / 2 - xy[..., 1] / cell
    row = (h - 1) / 2 - xy[..., 0] / cell
    grid = torch.stack([col * (2 / (w - 1)) - 1, row * (2 / (h - 1)) - 1], dim=-1)
    out = F.grid_sample(
        field, grid.unsqueeze(2), mode="bilinear", padding_mode="border", align_corners=True
    )
    return out[:, 0, :, 0]


def calc_goal_reach(xy: torch.Tensor, goal: torch.Tensor, tolerance: float) -> torch.Tensor:
    """Index of the first trajectory point within ``tolerance`` of the goal, or T if none.

    Args:
        xy: [N, S, T, 2] trajectories. goal: [N, 2] robot-frame goal [m].

    Returns:
        [N, S] int64 in [0, T].
    """
    near = (xy - goal[:, None, None, :]).square().sum(-1) <= tolerance**2
    t = xy.shape[2]
    idx = torch.arange(t).expand_as(near)
    return torch.where(near, idx, t).amin(-1)


def calc_clearance(
    field: torch.Tensor, xy: torch.Tensor, until: torch.Tensor, cell: float
) -> torch.Tensor:
    """Smallest obstacle distance along each trajectory, up to point ``until`` included.

    Args:
        field: [N, 1, H, W] distance field [m]. xy: [N, S, T, 2]. until: [N, S] last index counted.

    Returns:
        [N, S] distances of the robot centre to the nearest obstacle [m].
    """
    n, s, t, _ = xy.shape
    d = lookup_distance(field, xy.reshape(n, s * t, 2), cell).reshape(n, s, t)
    counted = torch.arange(t)[None, None, :] <= until[..., None]
    return torch.where(counted, d, FAR).amin(-1)


def calc_scores(
    v: torch.Tensor,
    w: torch.Tensor,
    xy: torch.Tensor,
    t: torch.Tensor,
    reach: torch.Tensor,
    clearance: torch.Tensor,
    goal: torch.Tensor,
    cfg: DWAConfig,
) -> torch.Tensor:
    """Weighted sum of the normalised heading, clearance, speed and goal-progress scores.

    heading: 1 - |angle between the end heading and the end-to-goal direction| / pi; clearance:
    (clearance - radius) / clearance_cap clipped to [0, 1]; speed: v / max_lin_vel; progress:
    decrease of the goal distance over max_lin_vel * predict_time. A prediction that reaches the
    goal is scored at its reaching point with full heading score and its goal distance as progress.

    Args:
        v, w: [N, S]. xy: [N, S, T, 2]. t: [T]. reach: [N, S] from :func:`calc_goal_reach`.
        clearance: [N, S] [m]. goal: [N, 2] [m].

    Returns:
        [N, S] scores (higher is better).
    """
    n_t = xy.shape[2]
    reached = reach < n_t
    end = torch.where(reached, reach, n_t - 1)
    end_xy = xy.gather(2, end[..., None, None].expand(-1, -1, 1, 2)).squeeze(2)  # [N, S, 2]
    end_theta = w * t[end]
    to_goal = goal[:, None, :] - end_xy
    bearing = wrap_angle(torch.atan2(to_goal[..., 1], to_goal[..., 0]) - end_theta)
    heading = torch.where(reached, 1.0, 1.0 - bearing.abs() / math.pi)
    dist0 = torch.linalg.vector_norm(goal, dim=-1)[:, None]
    dist1 = torch.where(reached, 0.0, torch.linalg.vector_norm(to_goal, dim=-1))
    progress = (dist0 - dist1) / (cfg.max_lin_vel * cfg.predict_time)
    clear = ((clearance - cfg.robot_radius) / cfg.clearance_cap).clamp(0.0, 1.0)
    speed = v / cfg.max_lin_vel
    return (
        cfg.heading_weight * heading
        + cfg.clearance_weight * clear
        + cfg.velocity_weight * speed
        + cfg.distance_weight * progress
    )


class DWAPolicy:
    """DWA as an evaluation policy: ``td = policy(td)`` writes ``td["action"]`` [N, 3] float32
    = (v [m/s], omega [rad/s], control_period [s]) from ``local_map`` and ``goal``.

    The policy keeps each robot's last command as its current velocity (the centre of the
    dynamic window) and resets it to zero where ``td["decisions"] == 0`` (a new episode). If no
    sample is admissible the robot stops and turns on the spot at max_ang_vel towards the goal
    (keeping the turning direction of a previous such turn), which a disc can always do; so it
    does when the best sample would leave it at rest without turning (``stuck_velocity``).
    A different batch size N than in the previous call starts every robot from rest.

    Args:
        cfg: DWAConfig. Defaults to DWAConfig().
    """

    def __init__(self, cfg: DWAConfig | None = None) -> None:
        self.cfg = cfg or DWAConfig()
        self.times = prediction_times(self.cfg)
        self.v: torch.Tensor | None = None  # [N] last commanded v [m/s]
        self.w: torch.Tensor | None = None  # [N] last commanded omega [rad/s]
        self.turning: torch.Tensor | None = None  # [N] last fallback turn direction (+-1, 0 none)

    def reset(self, n: int | None = None) -> None:
        """Forget the velocities (all robots start from rest at the next call)."""
        self.v = self.w = self.turning = None
        if n is not None:
            self.v, self.w, self.turning = torch.zeros(n), torch.zeros(n), torch.zeros(n)

    def plan(
        self, local_map: torch.Tensor, goal: torch.Tensor, v0: torch.Tensor, w0: torch.Tensor
    ) -> dict[str, torch.Tensor]:
        """One DWA step for every robot (stateless).

        Args:
            local_map: [N, 1, H, W] levels. goal: [N, 2] robot-frame goal [m].
            v0, w0: [N] current velocities.

        Returns:
            dict with ``v``, ``w`` [N] chosen command (NaN-free, fallback not applied),
            ``admissible`` [N] bool (some sample was admissible), and the samples ``v_samples``,
            ``w_samples``, ``valid``, ``score`` [N, S].
        """
        cfg = self.cfg
        cell = cfg.map_extent / local_map.shape[-1]
        goal = goal.float()
        field = calc_distance_field(local_map, cell, cfg.shadow_range, cfg.shadow_offset)
        v, w = sample_window(calc_dynamic_window(v0, w0, cfg), cfg)
        xy = predict_trajectories(v, w, self.times)
        reach = calc_goal_reach(xy, goal, cfg.goal_tolerance)
        clearance = calc_clearance(field, xy, reach, cell)
        # Keep radius + margin; where the robot is already closer than that (a start next to a
        # wall), accept predictions that do not come closer than it is now.
        here = lookup_distance(field, torch.zeros(goal.shape[0], 1, 2), cell)  # [N, 1]
        limit = torch.minimum(here, torch.full_like(here, cfg.robot_radius + cfg.safety_margin))
        valid = clearance >= limit
        score = calc_scores(v, w, xy, self.times, reach, clearance, goal, cfg)
        score = torch.where(valid, score, -math.inf)
        best = score.argmax(-1, keepdim=True)
        return {
            "v": v.gather(1, best).squeeze(1),
            "w": w.gather(1, best).squeeze(1),
            "admissible": valid.any(-1),
            "v_samples": v,
            "w_samples": w,
            "valid": valid,
            "score": score,
        }

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        cfg = self.cfg
        local_map = td.get(keys.LOCAL_MAP)
        n = local_map.shape[0]
        goal = td.get(keys.GOAL).reshape(n, 2)
        if self.v is None or self.v.shape[0] != n:
            self.reset(n)
        decisions = td.get(keys.DECISIONS, None)
        if decisions is not None:
            new = decisions.reshape(n) == 0
            self.v = torch.where(new, 0.0, self.v)
            self.w = torch.where(new, 0.0, self.w)
            self.turning = torch.where(new, 0.0, self.turning)
        out = self.plan(local_map, goal, self.v, self.w)
        towards = torch.where(goal[:, 1] >= 0, 1.0, -1.0)
        direction = torch.where(self.turning != 0, self.turning, towards)
        stuck = (
            (out["v"] < cfg.stuck_velocity)
            & (self.v < cfg.stuck_velocity)
            & (out["w"].abs() < 0.5 * cfg.max_ang_vel)
        )
        ok = out["admissible"] & ~stuck
        v = torch.where(ok, out["v"], 0.0)
        w = torch.where(ok, out["w"], direction * cfg.max_ang_vel)
        self.turning = torch.where(ok, 0.0, direction)
        self.v, self.w = v, w
        d = torch.full_like(v, cfg.control_period)
        td.set(keys.ACTION, torch.stack([v, w, d], dim=-1).to(torch.float32))
        return td
