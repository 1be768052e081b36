"""Egocentric local occupancy map rasterised from a laser scan (paper Sec. IV-A, after CAMDRL).

The map is ``size x size`` cells over ``extent x extent`` metres centred on the robot with its
heading up (row 0 = ahead). Each cell looks up the range of the beam nearest to its bearing (a
gather, no scatter), and gets one of four levels.
"""

from __future__ import annotations

import math

import torch

FREE = 0.0  # seen free
UNKNOWN = 1.0 / 3.0  # behind an obstacle, beyond range, or outside the field of view
FOOTPRINT = 2.0 / 3.0  # the robot's own disc
HIT = 1.0  # a laser return


class LocalMapRasterizer:
    """Builds ``[N, 1, size, size]`` local maps from ``[N, B]`` ranges.

    Args:
        n_beams: number of beams B spread evenly over ``fov``.
        fov: field of view [rad]. Defaults to pi (180 deg).
        max_range: laser range [m]. Defaults to 3.0.
        robot_radius: footprint radius [m]. Defaults to 0.17.
        size: cells per side. Defaults to 48.
        extent: side length [m]. Defaults to 6.0 (0.125 m cells).
    """

    def __init__(
        self,
        n_beams: int,
        fov: float = math.pi,
        max_range: float = 3.0,
        robot_radius: float = 0.17,
        size: int = 48,
        extent: float = 6.0,
    ) -> None:
        self.size = size
        self.cell = extent / size
        self.max_range = max_range
        centre = (size - 1) / 2
        idx = torch.arange(size, dtype=torch.float32)
        forward = (centre - idx)[:, None].expand(size, size) * self.cell  # row -> ahead [m]
        left = (centre - idx)[None, :].expand(size, size) * self.cell  # col -> left [m]
        self.rho = torch.hypot(forward, left).reshape(-1)  # [C] distance of each cell centre [m]
        bearing = torch.atan2(left, forward).reshape(-1)
        self.in_fov = bearing.abs() <= fov / 2
        beam = torch.floor((bearing + fov / 2) / (fov / n_beams)).long().clamp(0, n_beams - 1)
        self.beam = beam  # [C] nearest beam per cell
        footprint = self.rho <= robot_radius
        # Cells that depend on the scan: inside the field of view, within range, off the footprint.
        # Every other cell has a fixed level, kept in a template.
        active = self.in_fov & ~footprint & (self.rho <= max_range + self.cell)
        self.active = active.nonzero().squeeze(-1)  # [A]
        self.active_rho = self.rho[self.active]
        self.active_beam = beam[self.active]
        template = torch.full((size * size,), UNKNOWN)
        template[footprint] = FOOTPRINT
        self.template = template

    def __call__(self, ranges: torch.Tensor) -> torch.Tensor:
        """[N, B] ranges [m] -> [N, 1, size, size] levels."""
        n = ranges.shape[0]
        r = ranges.index_select(1, self.active_beam)  # [N, A]
        gap = self.active_rho[None, :] - r  # cell distance beyond the return [m]
        half = 0.5 * self.cell
        level = torch.full_like(r, UNKNOWN, dtype=self.template.dtype)
        level.masked_fill_(gap < -half, FREE)
        level.masked_fill_((gap.abs() <= half) & (r < self.max_range - 1e-6), HIT)
        out = self.template.expand(n, -1).clone()
        out.index_copy_(1, self.active, level)  # in place: no nested where, no scatter
        return out.reshape(n, 1, self.size, self.size)
