"""Pure batched torch kernels of the simulator: arcs, collision along arcs, laser, local map."""

from afst_rl.sim.field import ClearanceField
from afst_rl.sim.kinematics import arc_pose, to_robot_frame, to_world_frame, wrap_angle
from afst_rl.sim.laser import beam_angles, cast_rays
from afst_rl.sim.local_map import LocalMapRasterizer
from afst_rl.sim.robot import RobotSpec
from afst_rl.sim.sweep import ArcResult, sweep_arc

__all__ = [
    "ClearanceField",
    "arc_pose",
    "wrap_angle",
    "to_robot_frame",
    "to_world_frame",
    "cast_rays",
    "LocalMapRasterizer",
    "RobotSpec",
    "ArcResult",
    "beam_angles",
    "sweep_arc",
]
