"""Batched bilinear lookups of clearance fields (signed distance to obstacles) with grid_sample."""

from __future__ import annotations

import torch
import torch.nn.functional as F


class ClearanceField:
    """Clearance [m] of one map per robot (``[N, 1, H, W]``) or one map shared by all (``[1, 1, H, W]``).

    Outside the map the clearance reads 0, so the map border behaves like a wall.

    Args:
        clearance: float32 [M, 1, H, W], M = N or 1, row 0 = top of the map [m].
        resolution: cell size [m/px].
        origin: world (x, y) of the maps' lower-left corner [m].
        shared: one map ([1, 1, H, W]) used by every robot. Defaults to False.
    """

    def __init__(
        self,
        clearance: torch.Tensor,
        resolution: float,
        origin: tuple[float, float],
        shared: bool = False,
    ) -> None:
        if clearance.dim() != 4 or clearance.shape[1] != 1:
            raise ValueError(f"clearance must be [M, 1, H, W], got {tuple(clearance.shape)}")
        if shared and clearance.shape[0] != 1:
            raise ValueError(f"a shared field holds one map, got {clearance.shape[0]}")
        self.clearance = clearance
        self.shared = bool(shared)
        self.resolution = float(resolution)
        self.origin = (float(origin[0]), float(origin[1]))
        h, w = clearance.shape[-2:]
        # world -> normalised grid_sample coordinates (align_corners=True: -1/+1 at cell centres 0/W-1)
        self._sx = 2.0 / (self.resolution * (w - 1))
        self._bx = -1.0 - (self.origin[0] / self.resolution + 0.5) * 2.0 / (w - 1)
        self._sy = -2.0 / (self.resolution * (h - 1))
        self._by = 1.0 + (self.origin[1] / self.resolution + 0.5) * 2.0 / (h - 1)

    def subset(self, idx: torch.Tensor) -> ClearanceField:
        """The fields of robots ``idx`` (the shared field stays shared)."""
        if self.shared:
            return self
        return ClearanceField(self.clearance[idx], self.resolution, self.origin)

    @property
    def scale(self) -> tuple[float, float]:
        """d(grid coordinate) / d(world coordinate) for x and y [1/m]."""
        return self._sx, self._sy

    def to_grid(self, xy: torch.Tensor) -> torch.Tensor:
        """World points [..., 2] [m] -> grid_sample coordinates [..., 2]."""
        return torch.stack(
            [xy[..., 0] * self._sx + self._bx, xy[..., 1] * self._sy + self._by], dim=-1
        )

    def sample_grid(self, grid: torch.Tensor) -> torch.Tensor:
        """Clearance at grid_sample coordinates [N, P, 2] -> [N, P] [m] (bilinear)."""
        n, p, _ = grid.shape
        grid = grid.reshape(1, n * p, 1, 2) if self.shared else grid.reshape(n, p, 1, 2)
        out = F.grid_sample(
            self.clearance, grid, mode="bilinear", padding_mode="zeros", align_corners=True
        )
        return out.reshape(n, p)

    def sample(self, xy: torch.Tensor) -> torch.Tensor:
        """Clearance at world points ``xy`` [N, P, 2] -> [N, P] [m] (bilinear)."""
        return self.sample_grid(self.to_grid(xy))
