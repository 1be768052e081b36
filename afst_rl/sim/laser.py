"""2-D laser scanner: sphere tracing on the clearance field, batched over robots and beams."""

from __future__ import annotations

import math

import torch

from afst_rl.sim.field import ClearanceField


def cast_rays(
    field: ClearanceField,
    pose: torch.Tensor,
    angles: torch.Tensor,
    max_range: float = 3.0,
    iterations: int = 16,
) -> torch.Tensor:
    """Ranges of laser beams from the robot centre.

    Each beam advances by the clearance at its tip, a step that cannot cross an obstacle, so it
    converges onto the first surface; a beam that reaches ``max_range`` reads ``max_range``.
    Beams grazing a wall converge slowly and may read a little short.

    Args:
        field: clearance fields. pose: [N, 3]. angles: [B] beam angles relative to heading [rad].
        max_range: [m]. iterations: sphere-tracing steps.

    Returns:
        [N, B] ranges [m] in [0, max_range]; ``max_range`` means no return.
    """
    theta = pose[:, 2:3] + angles[None, :]  # [N, B]
    # March in grid_sample's normalised coordinates: g = g0 + r * g_dir.
    g0 = field.to_grid(pose[:, None, :2]).expand(-1, angles.shape[0], -1)  # [N, B, 2]
    g_dir = torch.stack(
        [torch.cos(theta) * field.scale[0], torch.sin(theta) * field.scale[1]], dim=-1
    )
    r = torch.zeros_like(theta)
    for _ in range(iterations):
        c = field.sample_grid(torch.addcmul(g0, r.unsqueeze(-1), g_dir))
        r = r.add_(c.clamp_(min=0.0)).clamp_(max=max_range)
    return r


def beam_angles(n_beams: int, fov: float = math.pi) -> torch.Tensor:
    """[B] beam angles relative to the heading [rad], centred in ``n_beams`` equal sectors of ``fov``."""
    return -fov / 2 + (torch.arange(n_beams, dtype=torch.float32) + 0.5) * (fov / n_beams)
