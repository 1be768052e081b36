"""The robot: a differential-drive disc (paper: TurtleBot 2)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class RobotSpec:
    """Geometry and velocity limits of a differential-drive disc robot.

    Args:
        radius: disc radius [m]. Defaults to 0.17.
        max_lin_vel: v_m, translational velocity limit [m/s]. Defaults to 0.6.
        max_ang_vel: omega_m, rotational velocity limit [rad/s]. Defaults to 0.9.
    """

    radius: float = 0.17
    max_lin_vel: float = 0.6
    max_ang_vel: float = 0.9

    def __post_init__(self) -> None:
        for name in ("radius", "max_lin_vel", "max_ang_vel"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0):
                raise ValueError(f"RobotSpec.{name} must be a positive number, got {value!r}")
