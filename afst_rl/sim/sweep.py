"""Drive arcs with collision and arrival checked *along* the arc, batched over robots."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from afst_rl.sim.field import ClearanceField
from afst_rl.sim.kinematics import arc_pose, arc_xy


@dataclass
class ArcResult:
    """Outcome of one decision for each robot.

    Attributes:
        tau: [N] executed time [s], <= the commanded duration.
        pose: [N, 3] pose at the end of the executed part.
        collided: [N] bool, contact before the commanded duration ended.
        arrived: [N] bool, came within the goal radius (and did not collide first).
        distance: [N] path length driven [m].
    """

    tau: torch.Tensor
    pose: torch.Tensor
    collided: torch.Tensor
    arrived: torch.Tensor
    distance: torch.Tensor


def _first_true(mask: torch.Tensor) -> torch.Tensor:
    """Index of the first True along the last dim, or its size if none. [N, M] -> [N]."""
    m = mask.shape[-1]
    idx = torch.arange(m, device=mask.device).expand_as(mask)
    return torch.where(mask, idx, m).min(dim=-1).values


def sweep_arc(
    field: ClearanceField,
    pose: torch.Tensor,
    v: torch.Tensor,
    w: torch.Tensor,
    duration: torch.Tensor,
    goal: torch.Tensor,
    radius: float,
    goal_radius: float = 0.3,
    step: float = 0.025,
    refine: int = 4,
    check_path: bool = True,
) -> ArcResult:
    """Drive each robot along its arc and stop at first contact or on reaching the goal.

    The arc is sampled every ``step`` metres of path (its end point included); the first sample
    whose clearance is below ``radius`` (contact) or whose goal distance is below ``goal_radius``
    (arrival) brackets the event, and ``refine`` bisection steps locate it to ``step / 2**refine``.
    A colliding robot stops at the last collision-free time, so it never ends inside an obstacle.
    A robot that turns on the spot (v = 0) cannot collide (it is a disc).

    Args:
        field: clearance fields of the robots' maps.
        pose: [N, 3] start poses; v, w, duration: [N] commanded (v [m/s], w [rad/s], d [s]).
        goal: [N, 2] goals [m]; radius: robot radius [m]; goal_radius: arrival radius [m].
        step: path-length sampling interval [m]. refine: bisection steps.
        check_path: True checks collision along the arc (above). False checks it at the end
            pose only, as the authors' img_env does: a colliding robot then drives its whole
            command (tau = d) and ends where the arc ends; arrival is still checked along the
            arc. For comparison only: the robot may pass through thin walls.
    """
    n = pose.shape[0]
    moving = v > 0
    # time between samples [s]; robots with v = 0 are not checked (clamped so v = d = 0 is not 0 / 0)
    dt = torch.where(moving, step / v.clamp_min(1e-9), duration.clamp_min(1e-9))
    count = int(torch.ceil((duration / dt).max()).item()) + 1 if n else 1
    count = max(count, 2)
    j = torch.arange(count, device=pose.device, dtype=pose.dtype)
    t = torch.minimum(j[None, :] * dt[:, None], duration[:, None])  # [N, M]
    t[:, -1] = duration
    xy = arc_xy(pose, v, w, t)  # [N, M, 2]
    goal_r2 = goal_radius**2

    def events(xy: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        unsafe = field.sample(xy) < radius
        near = (xy - goal[:, None, :]).square().sum(-1) < goal_r2
        return unsafe, near

    unsafe, near = events(xy)
    unsafe[:, 0] = False
    near[:, 0] = False
    if not check_path:
        unsafe[:, :-1] = False  # only the end pose counts
    unsafe &= moving[:, None]
    near &= moving[:, None]
    first_unsafe = _first_true(unsafe)
    first_near = _first_true(near)
    arrived = first_near < first_unsafe
    collided = (first_unsafe < count) & ~arrived
    event_idx = torch.minimum(first_near, first_unsafe).clamp(max=count - 1)
    hi = t.gather(1, event_idx[:, None]).squeeze(1)
    lo = t.gather(1, (event_idx - 1).clamp(min=0)[:, None]).squeeze(1)
    event = collided | arrived
    for _ in range(refine):
        mid = 0.5 * (lo + hi)
        u, nr = events(arc_xy(pose, v, w, mid[:, None]))
        hit = torch.where(collided, u[:, 0], nr[:, 0] | u[:, 0])
        hi = torch.where(hit, mid, hi)
        lo = torch.where(hit, lo, mid)
    tau = torch.where(collided, lo if check_path else duration, torch.where(arrived, hi, duration))
    tau = torch.where(event, tau, duration)
    end = arc_pose(pose, v, w, tau)
    return ArcResult(tau=tau, pose=end, collided=collided, arrived=arrived, distance=v * tau)
