"""Maps and scenarios: occupancy grids (images, ROS map_server files) and seeded episode streams."""

from afst_rl.world.grid_map import GridMap, MapError
from afst_rl.world.scenarios import (
    PAPER_SCENARIOS,
    SCENARIOS,
    Episode,
    FromMap,
    Scenario,
    make_scenario,
)

__all__ = [
    "GridMap",
    "MapError",
    "Episode",
    "Scenario",
    "FromMap",
    "SCENARIOS",
    "PAPER_SCENARIOS",
    "make_scenario",
]
