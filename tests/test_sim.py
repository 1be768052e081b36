"""Simulator kernels: exact arcs, collision/arrival along arcs, laser, local map."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from afst_rl.sim import (
    ClearanceField,
    LocalMapRasterizer,
    arc_pose,
    beam_angles,
    cast_rays,
    sweep_arc,
    wrap_angle,
)
from afst_rl.sim.local_map import FOOTPRINT, FREE, HIT, UNKNOWN
from afst_rl.world import GridMap

RADIUS = 0.17
RES = 0.05


def field_of(grid: GridMap) -> ClearanceField:
    clearance = torch.from_numpy(grid.clearance)[None, None]
    return ClearanceField(clearance, grid.resolution, grid.origin, shared=True)


def empty_grid(cells: int = 400) -> GridMap:
    return GridMap(np.zeros((cells, cells), np.uint8), RES)  # 20 x 20 m, walls only outside


def t32(*values) -> torch.Tensor:
    return torch.tensor(values, dtype=torch.float32)


def box_distance(xy: np.ndarray, grid: GridMap) -> np.ndarray:
    """Brute force: distance [m] from points [P, 2] to the union of obstacle cell squares
    (0 for a point inside an obstacle cell)."""
    cells = np.argwhere(grid.occupancy > 0).astype(float)
    centres = grid.pixel_to_world(cells)
    gap = np.maximum(np.abs(xy[:, None, :] - centres[None, :, :]) - 0.5 * grid.resolution, 0.0)
    return np.sqrt((gap**2).sum(-1)).min(axis=1)


# ---------------------------------------------------------------------------------- kinematics


def test_arc_pose_closed_form():
    g = torch.Generator().manual_seed(0)
    n = 200
    pose = torch.stack(
        [
            torch.rand(n, generator=g, dtype=torch.float64) * 10 - 5,
            torch.rand(n, generator=g, dtype=torch.float64) * 10 - 5,
            torch.rand(n, generator=g, dtype=torch.float64) * 2 * math.pi - math.pi,
        ],
        -1,
    )
    v = torch.rand(n, generator=g, dtype=torch.float64) * 0.6
    w = torch.rand(n, generator=g, dtype=torch.float64) * 1.8 - 0.9
    w = torch.where(w.abs() < 1e-3, torch.full_like(w, 0.5), w)  # w != 0
    t = torch.rand(n, generator=g, dtype=torch.float64) * 4
    out = arc_pose(pose, v, w, t)
    x0, y0, th0 = pose.unbind(-1)
    x = x0 + v / w * (torch.sin(th0 + w * t) - torch.sin(th0))
    y = y0 - v / w * (torch.cos(th0 + w * t) - torch.cos(th0))
    th = torch.atan2(torch.sin(th0 + w * t), torch.cos(th0 + w * t))
    torch.testing.assert_close(out[:, 0], x, atol=1e-9, rtol=0)
    torch.testing.assert_close(out[:, 1], y, atol=1e-9, rtol=0)
    torch.testing.assert_close(out[:, 2], th, atol=1e-9, rtol=0)
    # [N, M] times: each column is the same closed form
    tm = torch.stack([t, 0.5 * t], -1)
    out_m = arc_pose(pose, v, w, tm)
    assert out_m.shape == (n, 2, 3)
    torch.testing.assert_close(out_m[:, 0], out)
    torch.testing.assert_close(out_m[:, 1], arc_pose(pose, v, w, 0.5 * t))


def test_arc_pose_straight_and_rotation():
    pose = torch.tensor([[1.0, -2.0, 0.7], [0.0, 0.0, -3.0]], dtype=torch.float64)
    v = torch.tensor([0.5, 0.3], dtype=torch.float64)
    t = torch.tensor([2.0, 1.5], dtype=torch.float64)
    out = arc_pose(pose, v, torch.zeros(2, dtype=torch.float64), t)  # w = 0: straight line
    expected_xy = pose[:, :2] + (v * t)[:, None] * torch.stack(
        [torch.cos(pose[:, 2]), torch.sin(pose[:, 2])], -1
    )
    torch.testing.assert_close(out[:, :2], expected_xy, atol=1e-12, rtol=0)
    torch.testing.assert_close(out[:, 2], pose[:, 2])
    w = torch.tensor([0.9, -0.8], dtype=torch.float64)
    out = arc_pose(pose, torch.zeros(2, dtype=torch.float64), w, t)  # v = 0: turn on the spot
    torch.testing.assert_close(out[:, :2], pose[:, :2], atol=0, rtol=0)
    torch.testing.assert_close(out[:, 2], wrap_angle(pose[:, 2] + w * t))
    # -3.0 - 1.2 = -4.2 rad wraps to 2pi - 4.2
    assert out[1, 2].item() == pytest.approx(2 * math.pi - 4.2)


def test_wrap_angle():
    theta = torch.tensor(
        [0.0, math.pi, -math.pi, 3 * math.pi, 7.0, -7.0, 100.0], dtype=torch.float64
    )
    wrapped = wrap_angle(theta)
    assert torch.all(wrapped > -math.pi) and torch.all(wrapped <= math.pi)
    torch.testing.assert_close(torch.sin(wrapped), torch.sin(theta))
    torch.testing.assert_close(torch.cos(wrapped), torch.cos(theta))
    assert wrapped[1].item() == pytest.approx(math.pi)
    assert wrapped[2].item() == pytest.approx(math.pi)  # (-pi, pi]
    assert wrapped[4].item() == pytest.approx(7.0 - 2 * math.pi)


# ---------------------------------------------------------------------------------- sweep


def test_sweep_free_space_ends_at_closed_form():
    grid = empty_grid()
    g = torch.Generator().manual_seed(1)
    n = 64
    pose = torch.stack(
        [torch.full((n,), 10.0), torch.full((n,), 10.0), torch.rand(n, generator=g) * 6 - 3], -1
    )
    v = torch.rand(n, generator=g) * 0.6
    w = torch.rand(n, generator=g) * 1.8 - 0.9
    d = torch.rand(n, generator=g) * 4
    v[0], w[0] = 0.0, 0.5  # turn on the spot
    w[1] = 0.0  # straight
    goal = torch.tensor([[0.5, 0.5]]).expand(n, 2)  # 13 m away, never reached
    res = sweep_arc(field_of(grid), pose, v, w, d, goal, RADIUS)
    torch.testing.assert_close(res.tau, d, atol=0, rtol=0)
    assert not res.collided.any() and not res.arrived.any()
    x0, y0, th0 = pose.double().unbind(-1)
    vd, wd, td = v.double(), w.double(), d.double()
    safe_w = torch.where(wd == 0, torch.ones_like(wd), wd)
    x = torch.where(
        wd == 0,
        x0 + vd * td * torch.cos(th0),
        x0 + vd / safe_w * (torch.sin(th0 + wd * td) - torch.sin(th0)),
    )
    y = torch.where(
        wd == 0,
        y0 + vd * td * torch.sin(th0),
        y0 - vd / safe_w * (torch.cos(th0 + wd * td) - torch.cos(th0)),
    )
    torch.testing.assert_close(res.pose[:, 0].double(), x, atol=1e-5, rtol=0)
    torch.testing.assert_close(res.pose[:, 1].double(), y, atol=1e-5, rtol=0)
    torch.testing.assert_close(res.distance, v * d)


def random_room(rng: np.random.Generator) -> GridMap:
    occ = np.zeros((80, 80), np.uint8)  # 4 x 4 m
    occ[:2] = occ[-2:] = occ[:, :2] = occ[:, -2:] = 1
    for _ in range(8):
        r0, c0 = rng.integers(0, 76, 2)
        h, w = rng.integers(2, 16, 2)
        occ[r0 : r0 + h, c0 : c0 + w] = 1
    return GridMap(occ, RES)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sweep_never_ends_in_obstacle(seed):
    """Random rooms and random actions: the robot never ends (nor passes) inside an obstacle."""
    rng = np.random.default_rng(seed)
    grid = random_room(rng)
    free = np.argwhere(grid.clearance >= RADIUS + 0.01)
    n = 128
    xy = grid.pixel_to_world(free[rng.integers(len(free), size=n)].astype(float))
    pose = torch.tensor(np.c_[xy, rng.uniform(-np.pi, np.pi, n)], dtype=torch.float32)
    v = torch.tensor(rng.uniform(0, 0.6, n), dtype=torch.float32)
    w = torch.tensor(rng.uniform(-0.9, 0.9, n), dtype=torch.float32)
    d = torch.tensor(rng.uniform(0, 4, n), dtype=torch.float32)
    goal = torch.tensor(
        grid.pixel_to_world(free[rng.integers(len(free), size=n)].astype(float)),
        dtype=torch.float32,
    )
    res = sweep_arc(field_of(grid), pose, v, w, d, goal, RADIUS)
    assert res.collided.sum() > 10  # the test exercises collisions
    assert not (res.collided & res.arrived).any()
    assert torch.all(res.tau <= d) and torch.all(res.tau >= 0)
    quiet = ~res.collided & ~res.arrived
    torch.testing.assert_close(res.tau[quiet], d[quiet], atol=0, rtol=0)
    assert torch.all(res.tau[res.collided] < d[res.collided])
    torch.testing.assert_close(res.pose, arc_pose(pose, v, w, res.tau), atol=1e-5, rtol=0)
    tol = RADIUS - 0.5 * RES
    assert box_distance(res.pose[:, :2].double().numpy(), grid).min() >= tol
    # the whole executed path, densely resampled from the closed form
    s = torch.linspace(0, 1, 25, dtype=torch.float64)
    path = arc_pose(pose.double(), v.double(), w.double(), res.tau.double()[:, None] * s)
    assert box_distance(path[..., :2].reshape(-1, 2).numpy(), grid).min() >= tol
    # colliding robots stopped at contact, not early: 1 cm further the disc touches an obstacle
    c = res.collided
    later = torch.minimum(res.tau[c] + 0.01 / v[c], d[c])
    ahead = arc_pose(pose[c].double(), v[c].double(), w[c].double(), later.double())
    assert np.all(box_distance(ahead[:, :2].numpy(), grid) < RADIUS + 0.5 * RES)
    # arrived robots are within the goal radius
    a = res.arrived
    assert torch.all(torch.linalg.vector_norm(res.pose[a, :2] - goal[a], dim=-1) <= 0.3 + 1e-3)


def test_sweep_straight_into_wall():
    occ = np.zeros((200, 200), np.uint8)
    occ[:, 120:124] = 1  # wall face at x = 6.0 m
    grid = GridMap(occ, RES)
    pose = t32(4.0, 5.0, 0.0)[None].repeat(2, 1)
    pose[1, 2] = math.pi  # the other one drives away from the wall
    v, w, d = t32(0.5, 0.5), t32(0.0, 0.0), t32(4.0, 4.0)
    goal = t32(0.5, 9.5)[None].expand(2, 2)
    res = sweep_arc(field_of(grid), pose, v, w, d, goal, RADIUS)
    assert res.collided.tolist() == [True, False]
    assert not res.arrived.any()
    assert res.tau[0] < d[0] and res.tau[1] == d[1]
    gap = 6.0 - res.pose[0, 0].item()
    assert gap == pytest.approx(RADIUS, abs=0.01)
    assert res.tau[0].item() == pytest.approx((6.0 - RADIUS - 4.0) / 0.5, abs=0.02)
    assert float(grid.clearance_at(res.pose[0, :2].numpy())) == pytest.approx(RADIUS, abs=0.01)
    assert res.pose[0, 1].item() == pytest.approx(5.0, abs=1e-5)
    assert res.pose[1, 0].item() == pytest.approx(2.0, abs=1e-5)


def test_sweep_turning_on_the_spot_never_collides():
    occ = np.zeros((100, 100), np.uint8)
    occ[:, 50:] = 1
    grid = GridMap(occ, RES)
    pose = t32(2.5 - RADIUS - 0.01, 2.5, 0.0)[None]  # 1 cm from the wall
    res = sweep_arc(field_of(grid), pose, t32(0.0), t32(0.9), t32(3.0), t32(0.5, 0.5)[None], RADIUS)
    assert not res.collided.any() and res.tau.item() == 3.0
    assert res.pose[0, 2].item() == pytest.approx(float(wrap_angle(torch.tensor(2.7))))


def test_sweep_zero_duration_and_zero_velocity():
    """(0, 0, 0), (0, w, 0) and (v, w, 0) are valid actions: nothing moves, tau = 0."""
    grid = empty_grid()
    pose = t32(5.0, 5.0, 0.3)[None].repeat(3, 1)
    v, w, d = t32(0.0, 0.0, 0.5), t32(0.0, 0.5, 0.5), t32(0.0, 0.0, 0.0)
    for sub in ([0, 1, 2], [0], [0, 1]):  # also when no robot in the batch moves
        res = sweep_arc(field_of(grid), pose[sub], v[sub], w[sub], d[sub], t32(9, 9)[None], RADIUS)
        assert torch.all(res.tau == 0) and not res.collided.any() and not res.arrived.any()
        torch.testing.assert_close(res.pose, pose[sub], atol=1e-6, rtol=0)


def test_sweep_passes_goal_mid_arc():
    grid = empty_grid()
    pose = t32(5.0, 5.0, 0.0)[None].repeat(2, 1)
    v, w, d = t32(0.5, 0.5), t32(0.0, 0.4), t32(4.0, 4.0)
    # robot 0 drives straight at a goal 1 m ahead, robot 1 along an arc through its goal
    goal = torch.stack([t32(6.0, 5.0), arc_pose(pose[1:], v[1:], w[1:], t32(2.5))[0, :2]])
    res = sweep_arc(field_of(grid), pose, v, w, d, goal, RADIUS, goal_radius=0.3)
    assert res.arrived.all() and not res.collided.any()
    assert torch.all(res.tau < d)
    dist = torch.linalg.vector_norm(res.pose[:, :2] - goal, dim=-1)
    assert torch.all(dist <= 0.3 + 1e-3)
    assert torch.all(dist >= 0.3 - 0.01)  # it stops on entering the goal disc, not at the goal
    assert res.tau[0].item() == pytest.approx((1.0 - 0.3) / 0.5, abs=0.01)


# ---------------------------------------------------------------------------------- laser


def march(grid: GridMap, pose: np.ndarray, angles: np.ndarray, max_range: float) -> np.ndarray:
    """Brute-force ranges: walk each beam in 1 mm steps until an obstacle cell or the map edge."""
    s = np.arange(0.0, max_range + 1e-3, 1e-3)
    h, w = grid.shape
    out = np.full(len(angles), max_range)
    for i, theta in enumerate(pose[2] + angles):
        pts = np.c_[pose[0] + s * np.cos(theta), pose[1] + s * np.sin(theta)]
        rc = np.floor(grid.world_to_pixel(pts) + 0.5).astype(int)
        inside = (rc[:, 0] >= 0) & (rc[:, 0] < h) & (rc[:, 1] >= 0) & (rc[:, 1] < w)
        hit = ~inside
        hit[inside] = grid.occupancy[rc[inside, 0], rc[inside, 1]] > 0
        if hit.any():
            out[i] = s[np.argmax(hit)]
    return out


def test_cast_rays_against_ray_march():
    occ = np.zeros((200, 200), np.uint8)  # 10 x 10 m
    occ[:, 80:82] = 1  # wall face at x = 4.0 m
    grid = GridMap(occ, RES)
    poses = torch.tensor([[2.0, 5.0, 0.0], [2.0, 5.0, 0.3], [3.6, 4.0, 0.8], [6.0, 5.0, -2.5]])
    angles = beam_angles(90)
    ranges = cast_rays(field_of(grid), poses, angles, max_range=3.0)
    assert ranges.shape == (4, 90)
    assert ranges[0, 44].item() == pytest.approx(2.0, abs=0.02)  # straight at the wall
    back = 1.9 / abs(math.cos(-2.5 + angles[45].item()))  # to the wall's far face x = 4.1 m
    assert ranges[3, 45].item() == pytest.approx(back, abs=0.02)
    for i in range(4):
        expected = march(grid, poses[i].double().numpy(), angles.double().numpy(), 3.0)
        # never beyond the first surface
        assert np.all(ranges[i].numpy() <= expected + 0.02)
        # within 2 cm for beams that meet the wall at most 60 deg off its normal (grazing beams
        # converge slowly and may read short, as documented)
        steep = np.abs(np.cos(poses[i, 2].item() + angles.double().numpy())) >= 0.5
        assert steep.sum() >= 50
        np.testing.assert_allclose(ranges[i].numpy()[steep], expected[steep], atol=0.02)
    # beams more than 60 deg off the heading of robot 0 pass 0.5 m or more from the wall and
    # see nothing within range
    wide = angles.abs() > math.radians(60)
    assert torch.all(ranges[0, wide] == 3.0)
    assert torch.all((ranges >= 0) & (ranges <= 3.0))


def test_beam_angles():
    angles = beam_angles(90)
    assert angles.shape == (90,)
    spacing = math.pi / 90
    assert angles[0].item() == pytest.approx(-math.pi / 2 + spacing / 2)
    torch.testing.assert_close(angles.diff(), torch.full((89,), spacing))
    torch.testing.assert_close(angles, -angles.flip(0))


# ---------------------------------------------------------------------------------- local map


def cell_geometry(size: int = 48, extent: float = 6.0):
    """Hand-written: (forward, left) [m] of each cell centre, row 0 ahead, col 0 left."""
    cell = extent / size
    idx = np.arange(size)
    forward = ((size - 1) / 2 - idx)[:, None] * cell * np.ones((1, size))
    left = ((size - 1) / 2 - idx)[None, :] * cell * np.ones((size, 1))
    return forward, left, cell


def test_local_map_footprint_and_behind():
    raster = LocalMapRasterizer(90, robot_radius=RADIUS)
    out = raster(torch.full((2, 90), 3.0))  # nothing in range
    assert out.shape == (2, 1, 48, 48)
    levels = out[0, 0].numpy()
    forward, left, _ = cell_geometry()
    footprint = np.hypot(forward, left) <= RADIUS
    assert footprint.sum() == 4  # the four centre cells (0.088 m from the centre)
    assert np.all(levels[footprint] == FOOTPRINT)
    assert np.all(levels[~footprint & (forward < 0)] == UNKNOWN)  # behind the robot
    assert not np.any(levels == HIT)
    seen = ~footprint & (forward > 0) & (np.hypot(forward, left) < 3.0 - 0.125)
    assert np.all(levels[seen] == FREE)
    assert np.all(levels[np.hypot(forward, left) > 3.0 + 0.125] == UNKNOWN)  # beyond range
    assert np.isin(levels, np.float32([FREE, UNKNOWN, FOOTPRINT, HIT])).all()


def test_local_map_wall_ahead():
    raster = LocalMapRasterizer(90, robot_radius=RADIUS)
    wall = 1.5625  # forward distance of the centre of row 11: (23.5 - 11) * 0.125
    angles = beam_angles(90).double()
    ranges = (wall / torch.cos(angles)).clamp(max=3.0).float()[None]
    levels = raster(ranges)[0, 0].numpy()
    forward, left, cell = cell_geometry()
    for col in range(48):
        if abs(left[0, col]) > 1.0:
            continue  # stay well inside the cone where the wall is in range
        assert levels[11, col] == HIT, col
        assert np.all(levels[:11, col] == UNKNOWN)  # behind the wall
        assert np.all(levels[12:23, col] == FREE)  # between robot and wall
    assert np.all(levels[12:23, 16:32] == FREE)
    # every hit cell lies within half a cell of the wall line
    hits = levels == HIT
    assert hits.sum() > 10
    assert np.all(np.abs(forward[hits] - wall) <= cell / 2 + 1e-6)


def test_local_map_from_cast_rays():
    """Laser + rasteriser: a wall 1.5625 m ahead of a robot facing +x lands in row 11."""
    occ = np.zeros((200, 200), np.uint8)
    x_wall = 5.0 + 1.5625
    occ[:, int(round(x_wall / RES)) : int(round(x_wall / RES)) + 2] = 1
    grid = GridMap(occ, RES)
    ranges = cast_rays(field_of(grid), t32(5.0, 5.0, 0.0)[None], beam_angles(90))
    levels = LocalMapRasterizer(90)(ranges)[0, 0]
    assert torch.all(levels[11, 20:28] == HIT)
    assert torch.all(levels[12:23, 20:28] == FREE)


def test_local_map_equals_a_per_cell_loop():
    """Random scans: every cell's level follows the module docstring's rule, cell by cell."""
    raster = LocalMapRasterizer(90, robot_radius=RADIUS)
    ranges = (torch.rand(3, 90, generator=torch.Generator().manual_seed(0)) * 3.3).clamp(max=3.0)
    levels = raster(ranges)[:, 0].numpy()
    forward, left, cell = cell_geometry()
    for i in range(3):
        for row in range(48):
            for col in range(48):
                rho = math.hypot(forward[row, col], left[row, col])
                bearing = math.atan2(left[row, col], forward[row, col])
                if rho <= RADIUS:
                    want = FOOTPRINT
                elif abs(bearing) > math.pi / 2 or rho > 3.0 + cell:
                    want = UNKNOWN
                else:
                    beam = min(int((bearing + math.pi / 2) // (math.pi / 90)), 89)
                    r = float(ranges[i, beam])
                    if rho - r < -cell / 2:
                        want = FREE
                    elif rho - r <= cell / 2 and r < 3.0 - 1e-6:
                        want = HIT
                    else:
                        want = UNKNOWN
                assert levels[i, row, col] == pytest.approx(want), (i, row, col)
    assert torch.equal(raster(ranges.double()), raster(ranges))  # float32 levels either way


def test_one_angle_wrap_for_tensors_and_arrays():
    """wrap_angle is the one convention, (-pi, pi], for torch tensors and numpy arrays alike
    (the Planner used [-pi, pi) before); and each frame change is defined once in the package."""
    import ast
    from pathlib import Path

    from afst_rl.sim import wrap_angle

    angles = [-3 * math.pi, -math.pi, -0.5, 0.0, 0.5, math.pi, 3 * math.pi, 7.0]
    expected = [math.pi, math.pi, -0.5, 0.0, 0.5, math.pi, math.pi, 7.0 - 2 * math.pi]
    np.testing.assert_allclose(wrap_angle(np.array(angles)), expected, atol=1e-12)
    np.testing.assert_allclose(wrap_angle(torch.tensor(angles, dtype=torch.float64)), expected)
    package = Path(__file__).resolve().parents[1] / "afst_rl"
    defined: dict[str, int] = {}
    for path in package.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef):
                defined[node.name] = defined.get(node.name, 0) + 1
    assert defined["to_robot_frame"] == defined["to_world_frame"] == defined["wrap_angle"] == 1
    assert "_wrap" not in defined


def _wall_env(collision_check: str):
    """A 4 x 4 m room (0.05 m cells) with a 0.2 m wall at x = 1.9-2.1 m, y = 1-3 m; the robot
    at (1, 2) heading +x, towards the wall; the goal out of the way at (3.5, 0.5)."""
    from afst_rl.envs import NavigationEnv
    from afst_rl.world import FromMap, GridMap

    occ = np.zeros((80, 80), np.uint8)
    occ[[0, -1], :] = occ[:, [0, -1]] = 1
    occ[20:60, 38:42] = 1  # rows 20-59: y 1-3 m; columns 38-41: x 1.9-2.1 m
    scenario = FromMap(GridMap(occ, 0.05), tasks=[[1.0, 2.0, 0.0, 3.5, 0.5]])
    return NavigationEnv(scenario, num_envs=1, collision_check=collision_check)


@pytest.mark.parametrize(
    ("check", "d", "collided", "tau"),
    [
        ("arc", 3.0, True, (1.9 - 0.17 - 1.0) / 0.6),  # contact where the disc meets the wall
        ("end", 3.0, False, 3.0),  # the end pose (x = 2.8 m) is free: through the wall
        ("end", 1.7, True, 1.7),  # the end pose (x = 2.02 m) is inside the wall
        ("arc", 1.0, False, 1.0),  # stops at x = 1.6 m, short of the wall in both
        ("end", 1.0, False, 1.0),
    ],
)
def test_collision_at_the_end_pose_only_against_a_hand_computed_wall(check, d, collided, tau):
    from afst_rl import keys

    env = _wall_env(check)
    td = env.reset()
    td[keys.ACTION] = torch.tensor([[0.6, 0.0, d]])
    out = env.step(td)[keys.NEXT]
    assert bool(out[keys.COLLISION]) is collided
    assert float(out[keys.DURATION]) == pytest.approx(tau, abs=0.01)
    if not collided or check == "end":
        assert float(out[keys.POSE][0, 0]) == pytest.approx(1.0 + 0.6 * tau, abs=1e-4)


def test_collision_check_is_validated():
    with pytest.raises(ValueError, match="collision_check must be one of"):
        _wall_env("somewhere")
