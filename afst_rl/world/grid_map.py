"""Occupancy grid maps: gray images and ROS map_server files, with a metric distance field.

Frame convention (as ROS map_server): world x to the right, y up; ``origin`` is the world position
of the lower-left corner of the map; image row 0 is the *top* of the map.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import cv2
import numpy as np
import yaml

FREE = 0
OBSTACLE = 1


class MapError(ValueError):
    """A map file or map argument that cannot be used; the message says what to fix."""


def _read_gray(path: Path) -> np.ndarray:
    if not path.is_file():
        raise MapError(
            f"map image not found: '{path}' (check the path, or the 'image:' entry of the YAML)"
        )
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise MapError(
            f"cannot read map image '{path}': not an image OpenCV can decode (use PGM or PNG)"
        )
    if image.ndim == 3:
        if image.shape[2] == 4:
            image = cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY)
        else:
            image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if image.dtype == np.uint16:
        image = (image // 257).astype(np.uint8)
    if image.dtype != np.uint8:
        raise MapError(f"map image '{path}' has pixel type {image.dtype}; use an 8-bit gray image")
    return image


def ros_map_image(yaml_path: str | Path, image: str) -> Path:
    """The image file a ROS map YAML's ``image:`` entry names (relative to the YAML's folder)."""
    path = Path(str(image))
    return path if path.is_absolute() else Path(yaml_path).parent / path


MAX_MAP_SIZE = 10_000.0  # [m] the largest accepted map width or height (10 km)


def _check_size(shape: tuple[int, int], resolution: float) -> None:
    """A MapError unless an [H, W] px map at ``resolution`` [m/px] is at most
    :data:`MAX_MAP_SIZE` wide and high (a larger one is a resolution in the wrong unit)."""
    h, w = shape
    width, height = w * resolution, h * resolution
    if max(width, height) > MAX_MAP_SIZE:
        raise MapError(
            f"resolution {resolution:g} m/px makes the {w} x {h} px map {width:.6g} m x "
            f"{height:.6g} m, larger than {MAX_MAP_SIZE / 1000:g} km; resolution is in m/px, "
            f"e.g. 0.05 for 5 cm cells: set it to the map's cell size"
        )


def _check_resolution(resolution: float) -> float:
    try:
        resolution = float(resolution)
    except (TypeError, ValueError) as err:
        raise MapError(
            f"resolution must be a number of metres per pixel, got {resolution!r}"
        ) from err
    if not np.isfinite(resolution) or resolution <= 0:
        raise MapError(
            f"resolution must be a positive number of metres per pixel, got {resolution}"
        )
    return resolution


@dataclass(frozen=True, eq=False)
class GridMap:
    """A 2-D occupancy grid.

    Args:
        occupancy (np.ndarray): uint8 [H, W], 1 = obstacle (unknown cells count as obstacles),
            0 = free. Row 0 is the top of the map (largest y).
        resolution (float): cell size [m/px].
        origin (tuple[float, float]): world (x, y) of the map's lower-left corner [m].
            Defaults to (0, 0).
    """

    occupancy: np.ndarray
    resolution: float
    origin: tuple[float, float] = (0.0, 0.0)
    name: str = field(default="map", compare=False)
    _components: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        occ = np.asarray(self.occupancy)
        if occ.ndim != 2 or occ.shape[0] < 2 or occ.shape[1] < 2:
            raise MapError(
                f"occupancy must be a 2-D array of at least 2x2 cells, got shape {occ.shape}"
            )
        object.__setattr__(self, "occupancy", (occ != 0).astype(np.uint8))
        object.__setattr__(self, "resolution", _check_resolution(self.resolution))
        _check_size(occ.shape, self.resolution)
        ox, oy = (float(v) for v in self.origin)
        object.__setattr__(self, "origin", (ox, oy))

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_image(
        cls,
        path: str | Path,
        resolution: float,
        origin: tuple[float, float] = (0.0, 0.0),
        threshold: float = 0.5,
    ) -> GridMap:
        """Load a gray image: pixels darker than ``threshold`` (fraction of white) are obstacles.

        Args:
            path: image file (PNG, PGM, anything OpenCV reads).
            resolution: cell size [m/px].
            origin: world (x, y) of the lower-left corner [m].
            threshold: gray level in [0, 1] below which a pixel is an obstacle. Defaults to 0.5.
        """
        path = Path(path)
        resolution = _check_resolution(resolution)
        image = _read_gray(path)
        try:
            _check_size(image.shape, resolution)
        except MapError as err:
            raise MapError(f"map image '{path}': {err}") from None
        occupancy = (image.astype(np.float32) / 255.0 < threshold).astype(np.uint8)
        return cls(occupancy, resolution, tuple(origin), name=path.stem)

    @classmethod
    def from_ros_yaml(cls, path: str | Path) -> GridMap:
        """Load a ROS map_server map (YAML + PGM/PNG image).

        Occupancy probability of a pixel is ``(255 - value) / 255`` (``value / 255`` with
        ``negate: 1``); above ``occupied_thresh`` it is occupied, below ``free_thresh`` free, and in
        between unknown. Unknown cells are treated as obstacles. Only ``origin`` yaw 0 is supported.
        """
        path = Path(path)
        if not path.is_file():
            raise MapError(f"map YAML not found: '{path}'")
        try:
            meta = yaml.safe_load(path.read_text())
        except yaml.YAMLError as err:
            raise MapError(f"malformed map YAML '{path}': {err}") from err
        if not isinstance(meta, dict):
            raise MapError(
                f"malformed map YAML '{path}': expected a mapping of keys, got {type(meta).__name__}"
            )
        missing = [k for k in ("image", "resolution", "origin") if k not in meta]
        if missing:
            raise MapError(f"map YAML '{path}' lacks required key(s) {missing} (map_server format)")
        try:
            resolution = _check_resolution(meta["resolution"])
        except MapError as err:
            raise MapError(f"map YAML '{path}': key 'resolution': {err}") from None
        origin = meta["origin"]
        if not isinstance(origin, (list, tuple)) or len(origin) not in (2, 3):
            raise MapError(f"map YAML '{path}': origin must be [x, y, yaw], got {origin!r}")
        try:
            origin = [float(v) for v in origin]
        except (TypeError, ValueError):
            raise MapError(
                f"map YAML '{path}': key 'origin' must be three numbers [x, y, yaw] "
                f"(metres, metres, radians), got {meta['origin']!r}"
            ) from None
        if not all(math.isfinite(v) for v in origin):
            raise MapError(
                f"map YAML '{path}': key 'origin' must be finite numbers, got {meta['origin']!r}"
            )
        if len(origin) == 3 and abs(float(origin[2])) > 1e-9:
            raise MapError(
                f"map YAML '{path}': origin yaw {origin[2]} is not supported; rotate the image instead"
            )
        try:
            negate = int(meta.get("negate", 0))
            occupied_thresh = float(meta.get("occupied_thresh", 0.65))
            free_thresh = float(meta.get("free_thresh", 0.196))
        except (TypeError, ValueError) as err:
            raise MapError(
                f"map YAML '{path}': negate, occupied_thresh and free_thresh must be numbers ({err})"
            ) from err
        if not (math.isfinite(occupied_thresh) and math.isfinite(free_thresh)):
            raise MapError(
                f"map YAML '{path}': occupied_thresh and free_thresh must be finite, got "
                f"{occupied_thresh} and {free_thresh}"
            )
        if not 0.0 <= free_thresh <= occupied_thresh <= 1.0:
            raise MapError(
                f"map YAML '{path}': need 0 <= free_thresh <= occupied_thresh <= 1, "
                f"got free_thresh={free_thresh}, occupied_thresh={occupied_thresh}"
            )
        image = _read_gray(ros_map_image(path, meta["image"])).astype(np.float64)
        try:
            _check_size(image.shape, resolution)
        except MapError as err:
            raise MapError(f"map YAML '{path}': key 'resolution': {err}") from None
        mode = str(meta.get("mode", "trinary"))
        if mode == "raw":
            occupancy = ~(image < free_thresh * 100.0)
        else:
            p = image / 255.0 if negate else (255.0 - image) / 255.0
            occupancy = ~(p < free_thresh)  # occupied and unknown both block
        return cls(
            occupancy.astype(np.uint8),
            resolution,
            (float(origin[0]), float(origin[1])),
            name=path.stem,
        )

    @classmethod
    def load(cls, path: str | Path, resolution: float = 0.05) -> GridMap:
        """A ROS map_server YAML (``.yaml`` / ``.yml``, resolution and origin inside) or a gray
        image at ``resolution`` [m/px] (origin (0, 0))."""
        path = Path(path)
        if path.suffix in (".yaml", ".yml"):
            return cls.from_ros_yaml(path)
        return cls.from_image(path, resolution)

    def save_ros(self, path: str | Path) -> Path:
        """Write the map as a ROS map_server pair: ``path`` (YAML) and the PGM image beside it
        (obstacles 0, free 254, trinary mode); :meth:`from_ros_yaml` reads back this map."""
        path = Path(path)
        if path.suffix not in (".yaml", ".yml"):
            raise MapError(f"a ROS map is saved as a .yaml file, got '{path}'")
        path.parent.mkdir(parents=True, exist_ok=True)
        image = path.with_suffix(".pgm")
        pixels = np.where(self.occupancy > 0, 0, 254).astype(np.uint8)
        if not cv2.imwrite(str(image), pixels):
            raise MapError(f"cannot write the map image '{image}'")
        meta = {
            "image": image.name,
            "mode": "trinary",
            "resolution": float(self.resolution),
            "origin": [float(self.origin[0]), float(self.origin[1]), 0.0],
            "negate": 0,
            "occupied_thresh": 0.65,
            "free_thresh": 0.196,
        }
        path.write_text(yaml.safe_dump(meta, sort_keys=False))
        return path

    # ------------------------------------------------------------------ geometry
    @property
    def shape(self) -> tuple[int, int]:
        return self.occupancy.shape  # (H, W)

    @property
    def size(self) -> tuple[float, float]:
        """(width, height) [m]."""
        h, w = self.shape
        return w * self.resolution, h * self.resolution

    def world_to_pixel(self, xy: np.ndarray) -> np.ndarray:
        """World (x, y) [m], shape [..., 2] -> continuous (row, col), with pixel centres at integers."""
        xy = np.asarray(xy, dtype=np.float64)
        h, _ = self.shape
        col = (xy[..., 0] - self.origin[0]) / self.resolution - 0.5
        row = h - 0.5 - (xy[..., 1] - self.origin[1]) / self.resolution
        return np.stack([row, col], axis=-1)

    def pixel_to_world(self, rc: np.ndarray) -> np.ndarray:
        """(row, col), shape [..., 2] -> world (x, y) of the pixel centre [m]."""
        rc = np.asarray(rc, dtype=np.float64)
        h, _ = self.shape
        x = self.origin[0] + (rc[..., 1] + 0.5) * self.resolution
        y = self.origin[1] + (h - 0.5 - rc[..., 0]) * self.resolution
        return np.stack([x, y], axis=-1)

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Whether world points [..., 2] lie inside the map's rectangle."""
        xy = np.asarray(xy, dtype=np.float64)
        w, h = self.size
        x = xy[..., 0] - self.origin[0]
        y = xy[..., 1] - self.origin[1]
        return (x >= 0) & (x < w) & (y >= 0) & (y < h)

    @cached_property
    def distance(self) -> np.ndarray:
        """float32 [H, W]: distance from each cell centre to the nearest obstacle cell centre [m].

        Zero on obstacles; the area outside the map counts as obstacle.
        """
        h, w = self.shape
        free = np.zeros((h + 2, w + 2), np.uint8)  # a ring of obstacle around the map
        np.subtract(1, self.occupancy, out=free[1:-1, 1:-1])
        dist = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
        # OpenCV's result can differ in the last bit between two calls on one image (seen on a
        # loaded machine); the exact distance is the root of a whole number of squared cells, so
        # round to that: one map, one field (float32 holds the squares exactly below 1024 cells)
        if max(h, w) >= 700:
            dist = dist.astype(np.float64)
        out = np.multiply(dist, dist)  # one new contiguous array, then in place
        np.sqrt(np.rint(out, out=out), out=out)
        out = out.astype(np.float32, copy=False)
        return np.multiply(out, np.float32(self.resolution), out=out)

    @cached_property
    def clearance(self) -> np.ndarray:
        """float32 [H, W]: signed distance to the obstacle *boundary* [m] (cells are squares).

        ``distance - resolution / 2``: negative inside obstacles. This is the field the simulator
        samples bilinearly for collision checks and ray casting.
        """
        return self.distance - 0.5 * self.resolution

    def inflated_free(self, radius: float) -> np.ndarray:
        """bool [H, W]: cells where a disc of ``radius`` [m] centred on the cell hits no obstacle."""
        return self.clearance >= radius

    def clearance_at(self, xy: np.ndarray) -> np.ndarray:
        """Clearance [m] at world points [..., 2] (nearest cell; -inf outside the map)."""
        xy = np.asarray(xy, dtype=np.float64)
        rc = np.rint(self.world_to_pixel(xy)).astype(np.int64)
        h, w = self.shape
        inside = (
            self.contains(xy)
            & (rc[..., 0] >= 0)
            & (rc[..., 0] < h)
            & (rc[..., 1] >= 0)
            & (rc[..., 1] < w)
        )
        r = np.clip(rc[..., 0], 0, h - 1)
        c = np.clip(rc[..., 1], 0, w - 1)
        return np.where(inside, self.clearance[r, c], -np.inf)

    def components(self, radius: float) -> np.ndarray:
        """int32 [H, W]: connected components (8-connected) of the free space inflated by ``radius``;
        0 marks blocked cells."""
        key = round(float(radius), 6)
        if key not in self._components:
            free = self.inflated_free(radius).astype(np.uint8)
            self._components[key] = cv2.connectedComponents(free, connectivity=8)[1]
        return self._components[key]

    def check_pose(self, xy: np.ndarray, radius: float, what: str = "pose") -> None:
        """Raise a MapError unless the disc at world (x, y) is inside the map and collision-free."""
        xy = np.asarray(xy, dtype=np.float64)[:2]
        if not self.contains(xy):
            w, h = self.size
            ox, oy = self.origin
            raise MapError(
                f"{what} ({xy[0]:.3f}, {xy[1]:.3f}) is off the map "
                f"(x in [{ox:.2f}, {ox + w:.2f}), y in [{oy:.2f}, {oy + h:.2f}))"
            )
        c = float(self.clearance_at(xy))
        if c < radius:
            raise MapError(
                f"{what} ({xy[0]:.3f}, {xy[1]:.3f}) is inside an obstacle or too close to one: it "
                f"needs {radius:.3f} m of clearance (robot radius plus margin) and has {c:.3f} m; "
                "pick a free position"
            )

    def reachable(self, a_xy: np.ndarray, b_xy: np.ndarray, radius: float) -> bool:
        """Whether a disc of ``radius`` can drive from a to b (same inflated free component)."""
        labels = self.components(radius)
        ra, ca = np.rint(self.world_to_pixel(a_xy)).astype(int)
        rb, cb = np.rint(self.world_to_pixel(b_xy)).astype(int)
        h, w = self.shape
        if not (0 <= ra < h and 0 <= ca < w and 0 <= rb < h and 0 <= cb < w):
            return False
        return labels[ra, ca] != 0 and labels[ra, ca] == labels[rb, cb]
