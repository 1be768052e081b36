"""Exact circular-arc kinematics of a differential-drive robot (closed form, not Euler)."""

from __future__ import annotations

import math

import torch


def wrap_angle(theta):
    """Wrap angles [rad] to (-pi, pi], the project's one convention (a torch tensor or a numpy
    array: ``%`` is the floored remainder for both)."""
    return math.pi - (math.pi - theta) % (2 * math.pi)


def to_robot_frame(xy: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
    """World points [..., 2] [m] -> the frame of robots at ``pose`` [..., 3] (x forward, y left)
    [m]; ``pose`` broadcasts against the points."""
    rel = xy - pose[..., :2]
    c, s = torch.cos(pose[..., 2]), torch.sin(pose[..., 2])
    return torch.stack([c * rel[..., 0] + s * rel[..., 1], -s * rel[..., 0] + c * rel[..., 1]], -1)


def to_world_frame(xy: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
    """Robot-frame points [..., 2] of robots at ``pose`` [..., 3] -> the world frame [m]."""
    c, s = torch.cos(pose[..., 2]), torch.sin(pose[..., 2])
    return pose[..., :2] + torch.stack(
        [c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1]], dim=-1
    )


def arc_xy(pose: torch.Tensor, v: torch.Tensor, w: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """Position only of :func:`arc_pose`: [N, M, 2] for t [N, M] (cheaper, for sampling arcs)."""
    x, y, th = pose[:, 0:1], pose[:, 1:2], pose[:, 2:3]
    half = 0.5 * w[:, None] * t
    chord = v[:, None] * t * torch.sinc(half * (1.0 / math.pi))
    heading = th + half
    return torch.stack([x + chord * torch.cos(heading), y + chord * torch.sin(heading)], dim=-1)


def arc_pose(pose: torch.Tensor, v: torch.Tensor, w: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """Pose after driving (v, w) for time t from ``pose``.

    The chord of the arc has length ``v t sinc(w t / 2)`` and direction ``theta + w t / 2``, which
    is exact for every w, including w = 0 (straight line) and v = 0 (turn on the spot).

    Args:
        pose: [N, 3] (x, y, theta) [m, m, rad].
        v: [N] translational velocity [m/s].
        w: [N] rotational velocity [rad/s].
        t: [N] or [N, M] durations [s].

    Returns:
        [N, 3] or [N, M, 3] poses, theta wrapped to (-pi, pi].
    """
    extra = t.dim() - 1
    shape = (-1,) + (1,) * extra
    x, y, th = (pose[:, i].reshape(shape) for i in range(3))
    v = v.reshape(shape)
    w = w.reshape(shape)
    half = 0.5 * w * t
    chord = v * t * torch.sinc(half / math.pi)
    heading = th + half
    return torch.stack(
        [x + chord * torch.cos(heading), y + chord * torch.sin(heading), wrap_angle(th + w * t)],
        dim=-1,
    )
