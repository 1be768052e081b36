"""The robot backend builds the learned Planner with ``robot.max_duration``, the longest d its
loop holds a command, so the Planner's cap and the loop's are one setting."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from afst_rl.deploy import LaserScan, Planner
from afst_rl.robot import make_controllers
from afst_rl.world import make_scenario

AFST = Path(__file__).resolve().parents[1] / "checkpoints" / "afst.pt"


def test_robot_max_duration_caps_the_learned_planners_d(monkeypatch):
    """afst-eval backend=robot builds the Planner with robot.max_duration, the d the loop
    holds: a goal 100 m ahead in open space, whose uncapped d is above 4 s, gets d = 6 s with
    robot.max_duration=6 (not the Planner's default 4 s)."""
    import afst_rl.robot as robot_pkg
    from afst_rl.evaluation.cli import compose_eval
    from afst_rl.evaluation.robot import evaluate_robot

    class Built(Exception):  # stop once the controllers are built: no episode is run
        pass

    built = {}

    def capture(*args, **kwargs):
        built["make"] = make_controllers(*args, **kwargs)
        raise Built

    monkeypatch.setattr(robot_pkg, "make_controllers", capture)
    cfg = compose_eval(["backend=robot", "robot.max_duration=6.0", f"checkpoint={AFST}"])
    with pytest.raises(Built):
        evaluate_robot(cfg, [make_scenario("scatter1")], "afst")
    inc = math.pi / 90
    scan = LaserScan(np.full(90, np.inf), -math.pi / 2 + inc / 2, inc, 3.0)
    free = Planner.from_checkpoint(AFST, max_duration=1e9).plan(scan, [100.0, 0.0])
    assert free.d > 6.0  # uncapped, the network asks for more than either cap
    assert built["make"]().decide(scan, np.array([100.0, 0.0]), None).d == 6.0
