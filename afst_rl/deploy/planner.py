"""Laser-scan front end: a ROS-style 2-D scan and a goal in, a command (v, omega, d) out.

:class:`Planner` builds the policy's observation the way the simulator does — the scan's ranges
resampled onto the simulator's beams, then the same :class:`~afst_rl.sim.LocalMapRasterizer` —
and runs the checkpoint's :class:`~afst_rl.deploy.DecisionNet` on it.

The scan is read as ``sensor_msgs/LaserScan`` defines it (a ROS message works as it is, or use
:class:`LaserScan`): ``ranges[i]`` is measured at ``angle_min + i * angle_increment`` [rad],
counter-clockwise from the robot's heading (x forward, y left, REP 103), and the scan is taken
at the robot's centre (transform it into the base frame first if the laser sits elsewhere).
Values follow REP 117:

========================== =================================================================
reading                    read as
========================== =================================================================
``+inf``, or >= range_max  no return: nothing within the range (the simulator's ``laser_range``)
``-inf``                   an object closer than ``range_min``: a return at ``range_min``
``NaN``, or < range_min    no information: the beam's sector of the local map stays unknown
========================== =================================================================

The policy was trained on ``n_beams`` beams (90) evenly over a 180 deg field of view ahead and a
``laser_range`` of 3 m. Other scans are resampled: each simulated beam takes the nearest reading
among the scan's beams inside its sector (the nearest beam by angle when the scan is coarser),
and readings beyond ``laser_range`` become "no return". A scan that does not cover the field of
view, or whose ``range_max`` is shorter than ``laser_range``, is refused: the local map would show
free space the sensor never saw.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch
from torch import nn

from afst_rl import keys
from afst_rl.deploy.policy import load_decision_net
from afst_rl.sim import LocalMapRasterizer, beam_angles, wrap_angle


@dataclass(frozen=True)
class LaserScan:
    """The fields of ``sensor_msgs/LaserScan`` the planner reads.

    Args:
        ranges: [n] ranges [m] (inf / NaN as in REP 117).
        angle_min: angle of ``ranges[0]`` from the heading, counter-clockwise [rad].
        angle_increment: angle between consecutive readings [rad] (negative: clockwise scan).
        range_max: largest valid range of the sensor [m].
        range_min: smallest valid range of the sensor [m]. Defaults to 0.
        angle_max: angle of the last reading [rad], checked against ``angle_min``,
            ``angle_increment`` and the number of readings when given. Defaults to None.
    """

    ranges: Sequence[float] | np.ndarray
    angle_min: float
    angle_increment: float
    range_max: float
    range_min: float = 0.0
    angle_max: float | None = None


class Command(NamedTuple):
    """A decision: drive ``v`` [m/s] and ``omega`` [rad/s] for ``d`` [s]."""

    v: float
    omega: float
    d: float


class Planner:
    """ROS-style laser scan + goal in the robot frame -> (v, omega, d) of a trained policy.

    Args:
        net: (local_map [B, 1, 48, 48], goal [B, 2]) -> [B, 3] (v, omega, d) on torch
            tensors, e.g. a :class:`~afst_rl.deploy.DecisionNet`.
        n_beams: beams of the simulated laser the policy was trained with. Defaults to 90.
        fov: their field of view [rad], centred on the heading. Defaults to pi.
        laser_range: the simulated laser's range [m]. Defaults to 3.0.
        robot_radius: footprint radius drawn in the local map [m]. Defaults to 0.17.
        max_duration: longest d a command holds [s]; longer ones are clipped to it, as the
            simulator and the robot backend execute them. Defaults to 4.0.

    The defaults are :class:`~afst_rl.envs.NavigationEnv`'s. The networks' transforms keep v
    and omega inside the robot's limits (v in [0, v_m], |omega| <= omega_m), so only d, which
    TP-space leaves unbounded, is clipped.
    """

    def __init__(
        self,
        net: nn.Module | Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
        n_beams: int = 90,
        fov: float = math.pi,
        laser_range: float = 3.0,
        robot_radius: float = 0.17,
        max_duration: float = 4.0,
    ) -> None:
        if not (isinstance(n_beams, int) and n_beams >= 1):
            raise ValueError(f"n_beams must be a positive integer, got {n_beams!r}")
        if not 0 < fov <= 2 * math.pi:
            raise ValueError(f"fov must be in (0, 2 pi] rad, got {fov}")
        if not laser_range > 0:
            raise ValueError(f"laser_range must be > 0 m, got {laser_range}")
        if isinstance(max_duration, bool) or not (
            isinstance(max_duration, numbers.Real) and max_duration > 0
        ):
            raise ValueError(
                f"max_duration must be > 0 s (the longest d a command holds), got {max_duration!r}"
            )
        self.max_duration = float(max_duration)
        self.net = net.eval() if isinstance(net, nn.Module) else net
        self.n_beams, self.fov, self.laser_range = n_beams, float(fov), float(laser_range)
        self.angles = beam_angles(n_beams, fov).double().numpy()  # [B] beam centres [rad]
        self.rasterizer = LocalMapRasterizer(
            n_beams, fov=fov, max_range=laser_range, robot_radius=robot_radius
        )
        self._layout_cache: tuple | None = None  # (scan geometry, its layout)

    @classmethod
    def from_checkpoint(cls, checkpoint: str | Path, **kwargs) -> Planner:
        """A planner running the decision of a learned checkpoint (e.g. checkpoints/afst.pt)."""
        return cls(load_decision_net(checkpoint), **kwargs)

    @classmethod
    def from_exported(cls, path: str | Path, threads: int = 1, **kwargs) -> Planner:
        """A planner running an ``afst-export`` file: ``.onnx`` on onnxruntime (no torch
        needed for the network) or a TorchScript file, on ``threads`` thread(s)."""
        from afst_rl.deploy.export import load_exported

        run = load_exported(path, threads)
        return cls(
            lambda local_map, goal: torch.from_numpy(run(local_map.numpy(), goal.numpy())),
            **kwargs,
        )

    # ------------------------------------------------------------------ scan -> observation
    def resample(self, scan) -> np.ndarray:
        """A scan's ranges on the simulator's beams: float32 [n_beams] in [0, laser_range]
        (``laser_range``: no return; 0: no information, the sector stays unknown).

        A full-turn scan whose last reading lies within half an increment of the first's
        direction (Gazebo's 360 deg scan: ``angle_max - angle_min`` = 2 pi) drops that last,
        duplicate reading; a scan reaching further round is refused."""
        ranges = np.asarray(scan.ranges, dtype=np.float64).reshape(-1)
        inc, angle_min = float(scan.angle_increment), float(scan.angle_min)
        range_min, range_max = float(getattr(scan, "range_min", 0.0)), float(scan.range_max)
        if ranges.size == 0:
            raise ValueError("laser scan has no ranges")
        if not (math.isfinite(inc) and inc != 0.0 and math.isfinite(angle_min)):
            raise ValueError(
                f"laser scan needs a finite angle_min and a non-zero angle_increment, got "
                f"angle_min={angle_min}, angle_increment={inc}"
            )
        span = abs(inc) * (ranges.size - 1)  # [rad] from the first reading to the last
        # a 360 deg scan as Gazebo publishes it: the last reading repeats the first's direction
        repeats_first = ranges.size > 2 and abs(span - 2 * math.pi) <= abs(inc) / 2
        if span >= 2 * math.pi - 1e-9 and not repeats_first:
            raise ValueError(
                f"laser scan of {ranges.size} readings {math.degrees(inc):.3f} deg apart spans "
                f"{math.degrees(span):.1f} deg, a full turn or more, so readings would wrap onto "
                "the same directions; check angle_increment against the number of ranges"
            )
        angle_max = getattr(scan, "angle_max", None)
        if angle_max is not None:
            last = angle_min + inc * (ranges.size - 1)
            if not (math.isfinite(float(angle_max)) and abs(last - angle_max) <= abs(inc) + 1e-6):
                raise ValueError(
                    f"laser scan's angle_max {float(angle_max):.4f} rad does not match its "
                    f"{ranges.size} readings from angle_min {angle_min:.4f} in steps of "
                    f"{inc:.6f} rad (the last reading is at {last:.4f}); check the scan's "
                    "angle_increment and length"
                )
        if repeats_first:
            ranges = ranges[:-1]
        if not range_max >= self.laser_range:
            raise ValueError(
                f"laser scan range_max {range_max} m is shorter than the {self.laser_range} m "
                "the policy was trained with: its local map would show free space the sensor "
                "cannot see (use a longer-range scan or a policy trained with a shorter laser_range)"
            )
        sector, inside, order, starts, fill, nearest = self._layout(ranges.size, angle_min, inc)

        value = np.minimum(ranges, self.laser_range)  # returns beyond the laser range: none
        value[(ranges >= range_max) | (ranges == np.inf)] = self.laser_range  # no return
        value[ranges == -np.inf] = min(range_min, self.laser_range)  # too close to measure
        unknown = np.isnan(ranges) | (np.isfinite(ranges) & (ranges < range_min))
        value[unknown] = np.inf  # no information: ignored by the sector minimum below

        out = np.full(self.n_beams, np.inf)
        if starts.size:  # the nearest reading in each sector that has readings
            out[fill] = np.minimum.reduceat(value[inside][order], starts)
        out[~fill] = value[nearest]  # a coarser scan: the nearest reading by angle
        out[np.isinf(out)] = 0.0  # unknown: the rasteriser leaves a zero-range beam unknown
        return out.astype(np.float32)

    def _layout(self, n: int, angle_min: float, inc: float) -> tuple:
        """Where a scan's readings go, fixed by its geometry (cached: a sensor keeps it).

        Returns (sector [n], inside [n], order, starts, fill [B], nearest): reading i falls in
        the simulated beam ``sector[i]`` when ``inside[i]``; ``order`` sorts the inside readings
        by sector and ``starts`` begins each of the sectors ``fill`` that hold readings; the
        other sectors take the reading ``nearest`` to their beam.
        """
        key = (n, angle_min, inc)
        if self._layout_cache is not None and self._layout_cache[0] == key:
            return self._layout_cache[1]
        angles = wrap_angle(angle_min + inc * np.arange(n))
        inc = abs(inc)  # a clockwise scan (negative increment) reads the same
        gap = np.abs(wrap_angle(angles[None, :] - self.angles[:, None]))  # [B, n] [rad]
        if not (gap.min(axis=1) <= inc / 2 + 1e-6).all():
            raise ValueError(
                f"laser scan covers {math.degrees(angles.min()):.1f} to "
                f"{math.degrees(angles.max()):.1f} deg in steps of {math.degrees(inc):.2f} "
                f"deg; the policy needs readings around each of its {self.n_beams} beams over "
                f"{math.degrees(self.fov):.0f} deg centred on the heading (a narrower field of "
                "view cannot be filled in)"
            )
        sector = np.floor((angles + self.fov / 2) / (self.fov / self.n_beams)).astype(np.int64)
        inside = (sector >= 0) & (sector < self.n_beams)
        order = np.argsort(sector[inside], kind="stable")
        sorted_sector = sector[inside][order]
        fill = np.zeros(self.n_beams, dtype=bool)
        fill[sorted_sector] = True
        starts = np.flatnonzero(np.r_[True, np.diff(sorted_sector) != 0]) if order.size else order
        nearest = gap[~fill].argmin(axis=1)
        layout = (sector, inside, order, starts, fill, nearest)
        self._layout_cache = (key, layout)
        return layout

    def observe(self, scan, goal: Sequence[float] | np.ndarray) -> dict[str, np.ndarray]:
        """The policy's observation: ``local_map`` float32 [1, 48, 48] and ``goal`` float32 [2]
        (x forward, y left [m], in the robot frame)."""
        goal = np.asarray(goal, dtype=np.float32).reshape(-1)
        if goal.shape != (2,) or not np.isfinite(goal).all():
            raise ValueError(
                f"goal must be 2 finite numbers (x forward, y left) [m] in the robot frame, got {goal}"
            )
        ranges = torch.from_numpy(self.resample(scan))[None]
        return {keys.LOCAL_MAP: self.rasterizer(ranges)[0].numpy(), keys.GOAL: goal}

    @torch.inference_mode()
    def plan(self, scan, goal: Sequence[float] | np.ndarray) -> Command:
        """The command for this scan and goal: drive (v, omega) for d seconds (Mode1), or for
        the control interval and plan again (Mode2); d is clipped to [0, max_duration] as the
        simulator clips it. A non-finite decision raises a ValueError."""
        obs = self.observe(scan, goal)
        action = self.net(
            torch.from_numpy(obs[keys.LOCAL_MAP])[None], torch.from_numpy(obs[keys.GOAL])[None]
        )[0]
        v, omega, d = (float(x) for x in action)
        if not all(math.isfinite(x) for x in (v, omega, d)):
            raise ValueError(
                f"the network returned a non-finite command (v={v}, omega={omega}, d={d}); "
                "check the policy output"
            )
        return Command(v, omega, min(max(d, 0.0), self.max_duration))
