"""afst_rl.deploy.Planner: ROS-style scans from the simulator give the simulator's observation and
action back; other scan geometries are resampled or refused; REP 117 inf/NaN readings."""

from __future__ import annotations

import inspect
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from afst_rl import keys
from afst_rl.deploy import LaserScan, Planner, load_decision_net
from afst_rl.deploy.record import record_decisions
from afst_rl.envs import NavigationEnv
from afst_rl.evaluation.policies import load_learned
from afst_rl.sim import beam_angles, cast_rays
from afst_rl.sim.local_map import FREE, HIT, UNKNOWN

AFST = Path(__file__).parents[1] / "checkpoints" / "afst.pt"
L = 3.0  # the simulator's laser range [m]


@pytest.fixture(scope="module")
def planner():
    return Planner.from_checkpoint(AFST)


@pytest.fixture(scope="module")
def recording(planner):
    # batch 1, as the planner runs, so the network sees the same shapes
    return record_decisions(planner.net, 150, scenario="dense", seed=5, num_envs=1)


def ros_scan(ranges: np.ndarray, n: int = 90, fov: float = math.pi, range_max: float = L):
    """A simulated scan as a ROS driver sends it: +inf where nothing was hit."""
    ranges = np.where(ranges >= L, np.inf, ranges.astype(np.float64))
    inc = fov / n
    return LaserScan(list(ranges), -fov / 2 + inc / 2, inc, range_max, range_min=0.05)


def test_defaults_are_the_simulators():
    env = NavigationEnv(num_envs=1)
    params = inspect.signature(Planner).parameters
    assert params["n_beams"].default == env.angles.numel()
    assert params["laser_range"].default == env.laser_range
    assert params["robot_radius"].default == env.robot.radius
    assert params["max_duration"].default == env.max_duration
    p = Planner(torch.nn.Identity())
    torch.testing.assert_close(p.rasterizer.template, env.rasterizer.template)
    np.testing.assert_array_equal(p.angles.astype(np.float32), env.angles.numpy())


def test_simulator_scans_give_the_simulators_observation_and_action(planner, recording):
    assert (recording.ranges < L).any() and (recording.ranges >= L).any()  # hits and no-returns
    for t in range(len(recording.goal)):
        scan = ros_scan(recording.ranges[t])
        obs = planner.observe(scan, recording.goal[t])
        np.testing.assert_array_equal(obs[keys.LOCAL_MAP], recording.local_map[t])
        np.testing.assert_array_equal(obs[keys.GOAL], recording.goal[t])
        command = planner.plan(scan, recording.goal[t])
        np.testing.assert_array_equal(np.float32(command), recording.action[t])


def test_message_like_objects_and_clockwise_scans(planner, recording):
    """Any object with the LaserScan fields works (a sensor_msgs message); a clockwise scan
    (negative increment, e.g. a laser mounted upside down) reads the same."""

    class Msg:  # what rclpy hands a callback: ranges is an array('f')
        pass

    scan = ros_scan(recording.ranges[0])
    msg = Msg()
    msg.ranges = np.asarray(scan.ranges, np.float32)
    msg.angle_min, msg.angle_increment = scan.angle_min, scan.angle_increment
    msg.range_min, msg.range_max = scan.range_min, scan.range_max
    np.testing.assert_array_equal(planner.resample(msg), recording.ranges[0])
    flipped = LaserScan(
        scan.ranges[::-1], -scan.angle_min, -scan.angle_increment, scan.range_max, scan.range_min
    )
    np.testing.assert_array_equal(planner.resample(flipped), recording.ranges[0])


def test_rep117_readings(planner):
    ranges = np.full(90, 2.0)
    ranges[10] = np.nan  # erroneous: no information
    ranges[11] = 0.01  # below range_min: no information
    ranges[20] = np.inf  # no return
    ranges[21] = 8.0  # at range_max: no return
    ranges[22] = 5.0  # a return beyond the policy's laser range: none within it
    ranges[30] = -np.inf  # too close to measure: a return at range_min
    inc = math.pi / 90
    scan = LaserScan(ranges, -math.pi / 2 + inc / 2, inc, range_max=8.0, range_min=0.3)
    out = planner.resample(scan)
    assert out[10] == 0.0 and out[11] == 0.0
    assert out[20] == L and out[21] == L and out[22] == L
    assert out[30] == pytest.approx(0.3)
    assert out[0] == 2.0
    cells = planner.observe(scan, [1.0, 0.0])[keys.LOCAL_MAP].reshape(-1)
    r = planner.rasterizer
    near = np.zeros(cells.size, dtype=bool)
    near[r.active.numpy()] = r.active_rho.numpy() < 1.5
    beam = r.beam.numpy()
    assert (cells[near & (beam == 10)] == np.float32(UNKNOWN)).all()  # NaN: the sector unknown
    assert (cells[near & (beam == 0)] == np.float32(FREE)).all()  # free up to the 2 m return
    assert (cells[near & (beam == 20)] == np.float32(FREE)).all()  # no return: free
    assert (cells == np.float32(HIT)).any()


def test_finer_wider_scans_are_resampled(planner):
    """A 720-beam 360 deg scan of the same world: each simulated beam takes the nearest
    reading in its sector, so the local map agrees with the simulator's on most cells."""
    env = NavigationEnv("dense", num_envs=1, seed=2)
    td = env.reset()
    fine_angles = beam_angles(720, 2 * math.pi)
    fine = cast_rays(env.field, env.pose, fine_angles, L)[0].numpy()
    inc = 2 * math.pi / 720
    scan = ros_scan(fine, n=720, fov=2 * math.pi, range_max=12.0)
    out = planner.resample(scan)
    sector = np.floor((fine_angles.numpy() + math.pi / 2) / (math.pi / 90)).astype(int)
    for j in (0, 45, 89):  # the minimum of the 4 fine readings in each sector
        assert out[j] == pytest.approx(min(fine[sector == j].min(), L))
    local_map = planner.observe(scan, [1.0, 0.0])[keys.LOCAL_MAP]
    assert (local_map == td[keys.LOCAL_MAP][0].numpy()).mean() > 0.9
    assert inc > 0


def test_coarser_scans_take_the_nearest_reading(planner):
    inc = math.pi / 45  # 45 beams over 180 deg
    ranges = np.linspace(0.5, 2.5, 45)
    out = planner.resample(LaserScan(ranges, -math.pi / 2 + inc / 2, inc, range_max=4.0))
    np.testing.assert_allclose(out, np.repeat(ranges, 2), rtol=1e-6)


@pytest.mark.parametrize(
    "scan, match",
    [
        (LaserScan(np.ones(60), -math.pi / 3, math.pi / 90, 4.0), "field of view"),  # 120 deg
        (LaserScan(np.ones(90), -math.pi / 2, math.pi / 90, 2.0), "range_max 2.0 m is shorter"),
        (LaserScan([], -math.pi / 2, math.pi / 90, 4.0), "no ranges"),
        (LaserScan(np.ones(90), -math.pi / 2, 0.0, 4.0), "non-zero angle_increment"),
        # a rear-facing 180 deg scan covers as many degrees, but not the ones ahead
        (LaserScan(np.ones(180), math.pi / 2, math.pi / 180, 4.0), "field of view"),
        # 720 readings 1 deg apart: two turns, which would wrap onto the same sectors
        (LaserScan(np.ones(720), -math.pi, math.pi / 180, 4.0), "full turn or more"),
        # angle_max says 180 deg, but 360 readings 1 deg apart reach 359 deg
        (
            LaserScan(np.ones(360), -math.pi / 2, math.pi / 180, 4.0, angle_max=math.pi / 2),
            "angle_max 1.5708 rad does not match",
        ),
    ],
)
def test_refused_scans(planner, scan, match):
    with pytest.raises(ValueError, match=match):
        planner.resample(scan)


def test_angle_max_of_either_ros_convention_is_accepted(planner):
    """Drivers write angle_max as the last reading's angle, or one increment past it."""
    inc = math.pi / 89
    for angle_max in (math.pi / 2, math.pi / 2 + inc):
        scan = LaserScan(np.ones(90), -math.pi / 2, inc, 4.0, angle_max=angle_max)
        assert planner.resample(scan).shape == (90,)


def test_bad_goal(planner):
    inc = math.pi / 90
    scan = LaserScan(np.ones(90), -math.pi / 2 + inc / 2, inc, 4.0)
    with pytest.raises(ValueError, match="goal must be 2 finite numbers"):
        planner.plan(scan, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="goal must be 2 finite numbers"):
        planner.plan(scan, [np.nan, 0.0])


def _free_scan() -> LaserScan:
    """A scan of open space: no return on any of the simulator's 90 beams."""
    inc = math.pi / 90
    return LaserScan(np.full(90, np.inf), -math.pi / 2 + inc / 2, inc, range_max=L)


@pytest.mark.parametrize("ahead", [100.0, 1000.0])
def test_a_far_goal_gives_the_d_the_simulator_executes(planner, ahead):
    """A goal 100 m / 1000 m ahead in open space: the network asks for d > 4 s, and the Planner
    returns the command NavigationEnv.clip_action makes of it (d = max_duration = 4 s)."""
    obs = planner.observe(_free_scan(), [ahead, 0.0])
    with torch.no_grad():
        raw = planner.net(
            torch.from_numpy(obs[keys.LOCAL_MAP])[None], torch.from_numpy(obs[keys.GOAL])[None]
        )
    assert float(raw[0, 2]) > 4.0  # the uncapped decision is longer than the env executes
    executed = NavigationEnv(num_envs=1).clip_action(raw.float())[0]
    command = planner.plan(_free_scan(), [ahead, 0.0])
    assert command.d <= 4.0
    np.testing.assert_allclose(np.float32(command), executed.numpy(), rtol=1e-6)


def test_a_near_goal_gives_the_networks_command_unchanged(planner):
    obs = planner.observe(_free_scan(), [1.0, 0.2])
    with torch.no_grad():
        raw = planner.net(
            torch.from_numpy(obs[keys.LOCAL_MAP])[None], torch.from_numpy(obs[keys.GOAL])[None]
        )[0]
    assert 0 < float(raw[2]) < 4.0
    assert planner.plan(_free_scan(), [1.0, 0.2]) == tuple(float(x) for x in raw)


def test_max_duration_sets_the_cap():
    """A shorter cap clips d to it; v and omega stay the network's; bad caps are refused."""
    net = lambda local_map, goal: torch.tensor([[0.5, -0.25, 9.0]])  # noqa: E731
    assert Planner(net, max_duration=2.5).plan(_free_scan(), [5.0, 0.0]) == (0.5, -0.25, 2.5)
    assert Planner(net).plan(_free_scan(), [5.0, 0.0]) == (0.5, -0.25, 4.0)
    for bad in (0.0, -1.0, math.nan, True, "4"):
        with pytest.raises(ValueError, match="max_duration must be > 0 s"):
            Planner(net, max_duration=bad)
    nan_net = lambda local_map, goal: torch.tensor([[0.5, 0.0, math.nan]])  # noqa: E731
    with pytest.raises(ValueError, match="non-finite command"):
        Planner(nan_net).plan(_free_scan(), [5.0, 0.0])


def test_planner_decides_as_the_policy_on_the_simulators_observation(planner):
    """The Planner, fed the simulator's own laser scans as ROS messages, decides what the
    checkpoint's policy decides on the simulator's own observation: load_learned's Gaussian
    actor (its mean, the deterministic action) on the env's TensorDict, then the TP-space
    transform to (v, omega, d); at every decision of a dense episode stream, resets included."""
    loaded = load_learned(AFST)
    transform = loaded.action.transform()
    env = NavigationEnv("dense", num_envs=1, seed=5)
    td = env.reset()
    hits = ends = 0
    for _ in range(150):
        ranges = cast_rays(env.field, env.pose, env.angles, env.laser_range)[0].numpy()
        hits += int((ranges < L).any())
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            raw = loaded.policy(td.clone(False))[keys.ACTION]
        command = transform.to_base(raw)  # [1, 3] (v, omega, d)
        planned = planner.plan(ros_scan(ranges), td[keys.GOAL][0].numpy())
        np.testing.assert_allclose(np.float32(planned), command[0].numpy(), rtol=1e-6, atol=1e-6)
        td[keys.ACTION] = command
        out, td = env.step_and_maybe_reset(td)
        ends += int(out[keys.NEXT, keys.DONE].any())
    assert hits > 0 and ends > 0  # obstacles in view, and episodes that ended and restarted


def test_planner_on_the_exported_onnx_graph(planner, recording, tmp_path):
    from afst_rl.deploy.export import decision_errors, export_onnx

    path = export_onnx(load_decision_net(AFST), tmp_path / "afst.onnx")
    onnx_planner = Planner.from_exported(path)
    actions = np.array(
        [onnx_planner.plan(ros_scan(recording.ranges[t]), recording.goal[t]) for t in range(50)]
    )
    err = decision_errors(recording.action[:50], actions.astype(np.float32))
    assert err["arc"] <= 1e-5 and err["moving"] <= 1e-5
