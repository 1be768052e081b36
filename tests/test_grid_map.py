"""GridMap: ROS map_server loading, gray images, frames, distance field, shipped maps, errors."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

import afst_rl
from afst_rl.world import GridMap, MapError

MAPS = Path(afst_rl.__file__).parent / "assets" / "maps"
SHIPPED = sorted(p.stem for p in MAPS.glob("*.yaml"))

# A 4 x 6 map: black (0) = occupied, white (254) = free, 205 = unknown, plus two gray levels that
# fall on either side of the default free threshold 0.196 (p = (255 - v) / 255).
PIXELS = np.array(
    [
        [0, 254, 254, 205, 254, 254],
        [254, 254, 0, 254, 200, 254],
        [205, 254, 254, 254, 254, 215],
        [254, 0, 254, 254, 254, 0],
    ],
    dtype=np.uint8,
)


def ros_occupancy(pixels: np.ndarray, negate: int, free_thresh: float, occupied_thresh: float):
    """Hand-written map_server trinary rule, one pixel at a time: 1 = occupied or unknown."""
    out = np.zeros(pixels.shape, np.uint8)
    for (r, c), value in np.ndenumerate(pixels):
        p = value / 255.0 if negate else (255.0 - value) / 255.0
        if p > occupied_thresh:
            state = "occupied"
        elif p < free_thresh:
            state = "free"
        else:
            state = "unknown"
        out[r, c] = state != "free"
    return out


def write_map(
    tmp_path: Path,
    pixels: np.ndarray,
    ext: str = "pgm",
    resolution=0.1,
    origin=(-1.0, 2.0, 0.0),
    negate: int = 0,
    free_thresh: float = 0.196,
    occupied_thresh: float = 0.65,
    name: str = "m",
) -> Path:
    image = tmp_path / f"{name}.{ext}"
    assert cv2.imwrite(str(image), pixels)
    meta = {
        "image": image.name,
        "resolution": resolution,
        "origin": list(origin),
        "negate": negate,
        "occupied_thresh": occupied_thresh,
        "free_thresh": free_thresh,
    }
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(meta))
    return path


# ---------------------------------------------------------------------------------- ROS YAML


def test_hand_written_rule_sanity():
    expected = ros_occupancy(PIXELS, 0, 0.196, 0.65)
    # black, unknown (205 -> p = 0.196 is not < 0.196) and 200 are blocked; 254 and 215 are free
    assert expected[0, 0] == 1 and expected[0, 3] == 1 and expected[1, 4] == 1
    assert expected[0, 1] == 0 and expected[2, 5] == 0


@pytest.mark.parametrize("ext", ["pgm", "png"])
def test_ros_yaml_negate0_exact_occupancy(tmp_path, ext):
    grid = GridMap.from_ros_yaml(write_map(tmp_path, PIXELS, ext))
    np.testing.assert_array_equal(grid.occupancy, ros_occupancy(PIXELS, 0, 0.196, 0.65))
    assert grid.occupancy.dtype == np.uint8
    assert grid.shape == PIXELS.shape
    assert grid.resolution == 0.1
    assert grid.origin == (-1.0, 2.0)
    assert grid.name == "m"


@pytest.mark.parametrize("ext", ["pgm", "png"])
def test_ros_yaml_negate1_exact_occupancy(tmp_path, ext):
    # negate 1: p = value / 255, so the inverted image describes the same world
    inverted = (255 - PIXELS).astype(np.uint8)
    grid = GridMap.from_ros_yaml(write_map(tmp_path, inverted, ext, negate=1))
    expected = ros_occupancy(inverted, 1, 0.196, 0.65)
    np.testing.assert_array_equal(grid.occupancy, expected)
    np.testing.assert_array_equal(expected, ros_occupancy(PIXELS, 0, 0.196, 0.65))
    # and the same (non-inverted) image read with negate 1 flips black and white
    grid = GridMap.from_ros_yaml(write_map(tmp_path, PIXELS, ext, negate=1, name="n"))
    np.testing.assert_array_equal(grid.occupancy, ros_occupancy(PIXELS, 1, 0.196, 0.65))
    assert grid.occupancy[0, 0] == 0 and grid.occupancy[0, 1] == 1


def test_ros_yaml_thresholds_are_used(tmp_path):
    # free_thresh 0.5: 205 (p = 0.196) and 200 become free, black stays occupied
    grid = GridMap.from_ros_yaml(write_map(tmp_path, PIXELS, free_thresh=0.5, occupied_thresh=0.9))
    expected = ros_occupancy(PIXELS, 0, 0.5, 0.9)
    np.testing.assert_array_equal(grid.occupancy, expected)
    assert expected[0, 3] == 0 and expected[0, 0] == 1


def test_ros_yaml_color_png_is_converted_to_gray(tmp_path):
    color = np.repeat(PIXELS[..., None], 3, axis=2)
    grid = GridMap.from_ros_yaml(write_map(tmp_path, color, "png"))
    np.testing.assert_array_equal(grid.occupancy, ros_occupancy(PIXELS, 0, 0.196, 0.65))


def test_ros_yaml_image_path_relative_to_yaml(tmp_path, monkeypatch):
    sub = tmp_path / "maps"
    sub.mkdir()
    path = write_map(sub, PIXELS)
    monkeypatch.chdir(tmp_path)  # a relative image path must not depend on the working dir
    grid = GridMap.from_ros_yaml(Path("maps") / path.name)
    np.testing.assert_array_equal(grid.occupancy, ros_occupancy(PIXELS, 0, 0.196, 0.65))


# ---------------------------------------------------------------------------------- frames


def test_row0_is_top_and_origin_is_lower_left(tmp_path):
    pixels = np.full((5, 8), 254, np.uint8)
    pixels[0, 2] = 0  # top row
    grid = GridMap.from_ros_yaml(write_map(tmp_path, pixels, resolution=0.25, origin=(3.0, -1.0)))
    assert grid.occupancy[0, 2] == 1 and grid.occupancy.sum() == 1
    h, w = pixels.shape
    assert grid.size == pytest.approx((w * 0.25, h * 0.25))
    # the obstacle's cell centre: x = 3 + 2.5 * 0.25, y = -1 + (5 - 0.5) * 0.25 (top = largest y)
    centre = np.array([3.0 + 2.5 * 0.25, -1.0 + 4.5 * 0.25])
    np.testing.assert_allclose(grid.pixel_to_world(np.array([0.0, 2.0])), centre)
    np.testing.assert_allclose(grid.world_to_pixel(centre), [0.0, 2.0], atol=1e-12)
    assert grid.clearance_at(centre) < 0
    # its mirror image at the bottom of the map is free
    assert grid.clearance_at(np.array([centre[0], -1.0 + 0.5 * 0.25])) > 0
    # corners: origin is the lower-left corner of pixel (H-1, 0)
    np.testing.assert_allclose(grid.world_to_pixel(np.array([3.0, -1.0])), [h - 0.5, -0.5])
    np.testing.assert_allclose(grid.world_to_pixel(np.array([5.0, 0.25])), [-0.5, w - 0.5])
    ys = grid.pixel_to_world(np.stack([np.arange(h), np.zeros(h)], -1).astype(float))[:, 1]
    assert np.all(np.diff(ys) < 0)  # y decreases down the rows
    assert grid.contains(np.array([3.0, -1.0])) and not grid.contains(np.array([5.0, 0.0]))
    assert not grid.contains(np.array([2.99, 0.0])) and not grid.contains(np.array([4.0, 0.25]))


def test_world_pixel_round_trip():
    rng = np.random.default_rng(0)
    grid = GridMap(np.zeros((13, 17), np.uint8), 0.07, (-2.5, 4.25))
    xy = rng.uniform([-2.5, 4.25], [-2.5 + 17 * 0.07, 4.25 + 13 * 0.07], size=(100, 2))
    np.testing.assert_allclose(grid.pixel_to_world(grid.world_to_pixel(xy)), xy, atol=1e-12)
    rc = rng.uniform(-0.5, 12.5, size=(100, 2))
    np.testing.assert_allclose(grid.world_to_pixel(grid.pixel_to_world(rc)), rc, atol=1e-12)
    # integer pixels map to cell centres, brute force
    for r, c in itertools.product(range(13), range(17)):
        x, y = grid.pixel_to_world(np.array([r, c], float))
        assert x == pytest.approx(-2.5 + (c + 0.5) * 0.07)
        assert y == pytest.approx(4.25 + (13 - r - 0.5) * 0.07)


# ---------------------------------------------------------------------------------- from_image


def test_from_image_threshold(tmp_path):
    pixels = np.array([[0, 100, 127], [128, 200, 255]], np.uint8)
    path = tmp_path / "g.png"
    cv2.imwrite(str(path), pixels)
    grid = GridMap.from_image(path, 0.2, origin=(1.0, 1.0))
    np.testing.assert_array_equal(grid.occupancy, [[1, 1, 1], [0, 0, 0]])  # < 0.5 * 255
    assert grid.resolution == 0.2 and grid.origin == (1.0, 1.0) and grid.name == "g"
    grid = GridMap.from_image(path, 0.2, threshold=0.9)  # only 255 is >= 0.9 * 255
    np.testing.assert_array_equal(grid.occupancy, [[1, 1, 1], [1, 1, 0]])
    assert grid.origin == (0.0, 0.0)


# ---------------------------------------------------------------------------------- distance field


def brute_distance(occ: np.ndarray, res: float) -> np.ndarray:
    """Distance from each cell centre to the nearest obstacle centre, with a ring of obstacle cells
    around the map (outside counts as obstacle)."""
    h, w = occ.shape
    obstacles = [(r, c) for r, c in zip(*np.nonzero(occ), strict=True)]
    obstacles += [(r, c) for r in (-1, h) for c in range(-1, w + 1)]
    obstacles += [(r, c) for c in (-1, w) for r in range(h)]
    obs = np.array(obstacles, float)
    out = np.zeros((h, w))
    for r, c in itertools.product(range(h), range(w)):
        out[r, c] = np.min(np.hypot(obs[:, 0] - r, obs[:, 1] - c)) * res
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_distance_field_brute_force(seed):
    rng = np.random.default_rng(seed)
    occ = (rng.random((9, 14)) < 0.08).astype(np.uint8)
    occ[4, 7] = 1
    grid = GridMap(occ, 0.05)
    expected = brute_distance(occ, 0.05)
    np.testing.assert_allclose(grid.distance, expected, atol=1e-5)
    assert np.all(grid.distance[occ == 1] == 0)
    np.testing.assert_allclose(grid.clearance, expected - 0.025, atol=1e-5)
    radius = 0.08
    np.testing.assert_array_equal(grid.inflated_free(radius), expected - 0.025 >= radius)


def test_distance_field_empty_map_is_distance_to_border():
    grid = GridMap(np.zeros((6, 10), np.uint8), 0.5)
    r, c = np.meshgrid(np.arange(6), np.arange(10), indexing="ij")
    border = np.minimum.reduce([r + 1, 6 - r, c + 1, 10 - c]) * 0.5
    np.testing.assert_allclose(grid.distance, border, atol=1e-5)


def test_components_and_reachable():
    occ = np.zeros((20, 30), np.uint8)
    occ[:, 15] = 1  # a wall splits the map
    grid = GridMap(occ, 0.1)
    left, right = np.array([0.7, 1.0]), np.array([2.3, 1.0])
    assert grid.reachable(left, np.array([1.0, 1.5]), 0.2)
    assert not grid.reachable(left, right, 0.2)
    occ[10, 15] = 0  # a 1-cell gap lets a point through but not a 0.2 m disc
    grid = GridMap(occ, 0.1)
    assert grid.reachable(left, right, 0.01)
    assert not grid.reachable(left, right, 0.2)
    assert not grid.reachable(left, np.array([99.0, 1.0]), 0.01)  # off the map


def test_check_pose_messages():
    grid = GridMap(np.zeros((20, 20), np.uint8), 0.1)
    grid.check_pose(np.array([1.0, 1.0]), 0.2)
    with pytest.raises(MapError, match="off the map"):
        grid.check_pose(np.array([5.0, 1.0]), 0.2, what="goal")
    with pytest.raises(MapError, match="start .*obstacle"):
        grid.check_pose(np.array([0.1, 1.0]), 0.2, what="start")


# ---------------------------------------------------------------------------------- shipped maps


def test_shipped_maps_present():
    assert set(SHIPPED) == {"turtlebot3_world", "lse_arena", "depot", "willow-full", "tb3_sandbox"}
    assert (MAPS / "README.md").is_file()


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_map_loads(name):
    meta = yaml.safe_load((MAPS / f"{name}.yaml").read_text())
    pixels = cv2.imread(str(MAPS / meta["image"]), cv2.IMREAD_GRAYSCALE)
    grid = GridMap.from_ros_yaml(MAPS / f"{name}.yaml")
    assert grid.shape == pixels.shape
    assert grid.resolution == pytest.approx(meta["resolution"])
    assert grid.origin == pytest.approx(tuple(meta["origin"][:2]))
    p = pixels / 255.0 if meta["negate"] else (255.0 - pixels) / 255.0
    np.testing.assert_array_equal(grid.occupancy, p >= meta["free_thresh"])
    unknown = (p >= meta["free_thresh"]) & (p <= meta["occupied_thresh"])
    assert np.all(grid.occupancy[unknown] == 1)  # unknown -> obstacle
    if meta["free_thresh"] <= 50 / 255:  # 205 is unknown under the default free_thresh 0.196
        assert unknown[pixels == 205].all() and np.all(grid.occupancy[pixels == 205] == 1)
    assert np.all(grid.occupancy[pixels == 0] == 1)
    assert np.all(grid.occupancy[pixels >= 254] == 0)
    if name in ("turtlebot3_world", "tb3_sandbox"):  # mostly unknown outside the mapped area
        assert grid.occupancy.mean() > 0.9
    free = grid.inflated_free(0.22)
    assert free.sum() > 1000  # room for a TurtleBot
    assert grid.clearance.dtype == np.float32


# ---------------------------------------------------------------------------------- errors


def test_missing_yaml(tmp_path):
    with pytest.raises(MapError, match="YAML not found"):
        GridMap.from_ros_yaml(tmp_path / "nope.yaml")


def test_missing_image(tmp_path):
    path = write_map(tmp_path, PIXELS)
    (tmp_path / "m.pgm").unlink()
    with pytest.raises(MapError, match="image not found.*m.pgm"):
        GridMap.from_ros_yaml(path)
    with pytest.raises(MapError, match="image not found"):
        GridMap.from_image(tmp_path / "m.pgm", 0.05)


def test_unreadable_image(tmp_path):
    path = write_map(tmp_path, PIXELS)
    (tmp_path / "m.pgm").write_text("this is not an image\n")
    with pytest.raises(MapError, match="cannot read map image"):
        GridMap.from_ros_yaml(path)
    with pytest.raises(MapError, match="cannot read map image"):
        GridMap.from_image(tmp_path / "m.pgm", 0.05)


@pytest.mark.parametrize("resolution", [0, -0.05, math.nan, math.inf, "abc"])
def test_bad_resolution_from_image(tmp_path, resolution):
    path = tmp_path / "g.png"
    cv2.imwrite(str(path), PIXELS)
    with pytest.raises(MapError, match="resolution"):
        GridMap.from_image(path, resolution)


@pytest.mark.parametrize("resolution", ["0", "-0.05", ".nan", "abc"])
def test_bad_resolution_yaml(tmp_path, resolution):
    path = write_map(tmp_path, PIXELS)
    text = path.read_text().replace("resolution: 0.1", f"resolution: {resolution}")
    assert text != path.read_text()
    path.write_text(text)
    with pytest.raises(MapError, match="resolution"):
        GridMap.from_ros_yaml(path)


@pytest.mark.parametrize(
    "origin, match",
    [
        ("[a, b, 0]", "key 'origin' must be three numbers"),
        ("[.nan, 0.0, 0.0]", "key 'origin' must be finite"),
        ("[0.0, .inf, 0.0]", "key 'origin' must be finite"),
        ("[1.0]", "origin must be \\[x, y, yaw\\]"),
    ],
)
def test_bad_origin_names_the_file_and_the_key(tmp_path, origin, match):
    path = write_map(tmp_path, PIXELS)
    text = path.read_text()
    start = text.index("origin:")
    end = text.index("\n", text.index("- 0.0", start)) + 1  # the three list lines
    path.write_text(text[:start] + f"origin: {origin}\n" + text[end:])
    with pytest.raises(MapError, match=match) as err:
        GridMap.from_ros_yaml(path)
    assert f"'{path}'" in str(err.value)


def test_bad_resolution_yaml_names_the_file(tmp_path):
    path = write_map(tmp_path, PIXELS)
    path.write_text(path.read_text().replace("resolution: 0.1", "resolution: fine"))
    with pytest.raises(MapError, match="key 'resolution'") as err:
        GridMap.from_ros_yaml(path)
    assert f"'{path}'" in str(err.value)


def test_bad_resolution_constructor():
    with pytest.raises(MapError, match="resolution"):
        GridMap(np.zeros((3, 3), np.uint8), 0.0)
    with pytest.raises(MapError, match="2-D"):
        GridMap(np.zeros(5, np.uint8), 0.1)


def test_malformed_yaml(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("image: [unclosed\nresolution: 0.05\n")
    with pytest.raises(MapError, match="malformed map YAML"):
        GridMap.from_ros_yaml(path)


@pytest.mark.parametrize("text", ["- a\n- b\n", "just a string\n", ""])
def test_yaml_not_a_mapping(tmp_path, text):
    path = tmp_path / "list.yaml"
    path.write_text(text)
    with pytest.raises(MapError, match="mapping"):
        GridMap.from_ros_yaml(path)


def test_yaml_missing_resolution(tmp_path):
    path = tmp_path / "m.yaml"
    cv2.imwrite(str(tmp_path / "m.pgm"), PIXELS)
    path.write_text("image: m.pgm\norigin: [0, 0, 0]\n")
    with pytest.raises(MapError, match="resolution"):
        GridMap.from_ros_yaml(path)


def test_yaml_nonzero_origin_yaw(tmp_path):
    path = write_map(tmp_path, PIXELS, origin=(0.0, 0.0, 0.5))
    with pytest.raises(MapError, match="yaw"):
        GridMap.from_ros_yaml(path)
    # yaw 0 (or absent) is accepted
    GridMap.from_ros_yaml(write_map(tmp_path, PIXELS, origin=(0.0, 0.0), name="two"))


def test_yaml_bad_origin_and_thresholds(tmp_path):
    with pytest.raises(MapError, match="origin"):
        GridMap.from_ros_yaml(write_map(tmp_path, PIXELS, origin=(1.0,)))
    with pytest.raises(MapError, match="free_thresh"):
        GridMap.from_ros_yaml(write_map(tmp_path, PIXELS, free_thresh=0.9, occupied_thresh=0.5))
