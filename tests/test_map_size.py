"""A map's resolution in the wrong unit (e.g. resolution=1e9 for a gray image) is refused: no map
wider or higher than 10 km is accepted, from a gray image, a ROS map YAML or an array."""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from afst_rl.evaluation.cli import main as eval_main
from afst_rl.world import GridMap, MapError, make_scenario

W, H = 200, 100  # [px] of the test maps
LIMIT = 10_000.0  # [m] the largest accepted width or height


def _image(tmp_path: Path) -> Path:
    pixels = np.full((H, W), 254, np.uint8)
    pixels[:, :3] = 0  # a wall
    path = tmp_path / "plain.png"
    assert cv2.imwrite(str(path), pixels)
    return path


def _ros_yaml(tmp_path: Path, resolution: float) -> Path:
    image = _image(tmp_path)
    path = tmp_path / "plain.yaml"
    meta = {"image": image.name, "resolution": resolution, "origin": [0.0, 0.0, 0.0]}
    path.write_text(yaml.safe_dump(meta))
    return path


def test_a_plain_image_at_a_huge_resolution_is_refused(tmp_path):
    image = _image(tmp_path)
    width = W * 1e9  # [m] what 1e9 m/px would make of the image
    with pytest.raises(MapError) as err:
        GridMap.from_image(image, 1e9)
    message = str(err.value)
    assert str(image) in message and "resolution 1e+09 m/px" in message
    assert f"{width:.6g} m" in message and "resolution is in m/px, e.g. 0.05" in message
    with pytest.raises(MapError, match=re.escape("resolution 1e+09 m/px")):
        make_scenario("from_map", map=str(image), resolution=1e9)  # the from_map scenario


def test_the_limit_is_10_km_wide_or_high(tmp_path):
    """W px at LIMIT / W m/px are exactly 10 km and load; a little more is refused (the width,
    the larger side, decides; the height alone would still fit)."""
    image = _image(tmp_path)
    grid = GridMap.from_image(image, LIMIT / W)
    assert grid.size[0] == pytest.approx(LIMIT)
    with pytest.raises(MapError, match="larger than 10 km"):
        GridMap.from_image(image, LIMIT / W * 1.001)
    with pytest.raises(MapError, match="larger than 10 km"):  # an array map: the same rule
        GridMap(np.zeros((H, W), np.uint8), LIMIT / W * 1.001)
    assert GridMap.from_image(image, 0.05).size == pytest.approx((W * 0.05, H * 0.05))


def test_a_ros_yaml_with_a_huge_resolution_is_refused(tmp_path):
    path = _ros_yaml(tmp_path, 1e9)
    with pytest.raises(MapError) as err:
        GridMap.load(path)
    message = str(err.value)
    assert f"map YAML '{path}': key 'resolution'" in message
    assert f"{W * 1e9:.6g} m x {H * 1e9:.6g} m" in message
    assert GridMap.load(_ros_yaml(tmp_path, 0.05)).size == pytest.approx((W * 0.05, H * 0.05))


def test_afst_eval_prints_one_error_line(tmp_path, capsys):
    code = eval_main(
        [
            "method=dwa",
            "scenario=from_map",
            f"map={_image(tmp_path)}",
            "resolution=1e9",
            "episodes=1",
            f"output_dir={tmp_path / 'out'}",
        ]
    )
    assert code == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error:")]
    assert len(err) == 1 and "resolution 1e+09 m/px" in err[0]
    assert not (tmp_path / "out" / "results.csv").exists()
