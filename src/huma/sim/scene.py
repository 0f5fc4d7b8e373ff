"""A navigable 2.5-D floor plan: a height grid plus the derived navigation fields.

Everything downstream (episodes, crowd, rendering, metrics, policies) sees only ``Scene``, so
procedural layouts, ROS ``map_server`` maps and meshes are interchangeable. The navigable area
follows Habitat's navmesh rule: the robot centre may stand where the clearance to any obstacle is
at least the robot radius, restricted to the largest connected island.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy import ndimage

from huma.sim import geodesic
from huma.sim.gridtransforms import squared_distance_to_false

ROBOT_RADIUS = 0.25
HUMAN_RADIUS = 0.3
WALL_HEIGHT = 2.6
MIN_GRID_CELLS = 3


@dataclass(eq=False)
class Scene:
    """Height grid (row 0 = lowest y) with resolution, origin and navigation helpers.

    ``height[i, j]`` is the top of the obstacle in cell (i, j) in metres, 0 for free floor; walls
    and space outside the map hold at least ``ceiling_height``.
    """

    height: np.ndarray
    resolution: float
    origin: tuple[float, float]
    ceiling_height: float = WALL_HEIGHT
    name: str = "scene"
    robot_radius: float = ROBOT_RADIUS
    field_cache_bytes: int = 512 * 2**20
    """How many bytes of geodesic fields ``geodesic_field`` keeps (oldest dropped first); on a
    2000 x 2000-cell map a whole-map field is 32 MB, an episode's window (``GeodesicField``) a
    few MB."""
    _fields: dict = field(default_factory=dict, repr=False)
    _goal_fields: dict = field(default_factory=dict, repr=False)  # geodesic_field's cache
    _paths: dict = field(default_factory=dict, repr=False)  # shortest_path's cache

    def __post_init__(self) -> None:
        self.height = np.ascontiguousarray(self.height, dtype=np.float32)
        if self.height.ndim != 2 or min(self.height.shape) < MIN_GRID_CELLS:
            raise ValueError(f"{self.name}: height grid must be 2-D and at least {MIN_GRID_CELLS}x{MIN_GRID_CELLS}, "
                             f"got {self.height.shape}")
        if not self.resolution > 0:
            raise ValueError(f"{self.name}: resolution must be positive, got {self.resolution}")
        self.origin = (float(self.origin[0]), float(self.origin[1]))

    # ----------------------------------------------------------------- geometry
    @property
    def shape(self) -> tuple[int, int]:
        return self.height.shape

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) in metres."""
        rows, cols = self.height.shape
        ox, oy = self.origin
        return ox, ox + cols * self.resolution, oy, oy + rows * self.resolution

    def contains(self, xy) -> bool:
        """Whether ``xy`` lies on the grid (inside the map's extent; NaN never does)."""
        xmin, xmax, ymin, ymax = self.extent
        return bool(xmin <= xy[0] < xmax and ymin <= xy[1] < ymax)

    def world_to_cell(self, xy) -> tuple[int, int]:
        return (
            int(np.floor((xy[1] - self.origin[1]) / self.resolution)),
            int(np.floor((xy[0] - self.origin[0]) / self.resolution)),
        )

    def cell_to_world(self, i: int, j: int) -> np.ndarray:
        return np.array(
            [self.origin[0] + (j + 0.5) * self.resolution, self.origin[1] + (i + 0.5) * self.resolution]
        )

    @cached_property
    def free(self) -> np.ndarray:
        """Cells with no obstacle at all (floor)."""
        return self.height <= 0.0

    def clearance_mask(self, radius: float) -> np.ndarray:
        """Free cells whose centre is at least ``radius`` from any obstacle cell, largest island."""
        key = ("clearance", round(radius, 4))
        if key not in self._fields:
            self._fields[key] = largest_component(self.clear_of_obstacles(radius))
        return self._fields[key]

    def clear_of_obstacles(self, radius: float) -> np.ndarray:
        """Free cells whose centre is at least ``radius`` from any obstacle cell, on every island."""
        dist = self._obstacle_distance
        # distance from a cell centre to the nearest obstacle cell's edge is about dist - res/2
        return (dist - 0.5 * self.resolution) >= radius - 1e-6

    @cached_property
    def _obstacle_distance(self) -> np.ndarray:
        """Euclidean distance (m) from each cell centre to the nearest obstacle cell's centre."""
        return np.sqrt(squared_distance_to_false(self.free)) * self.resolution

    def island_count(self) -> int:
        """How many separate areas the robot could stand on; only the largest is navigable."""
        return int(ndimage.label(self.clear_of_obstacles(self.robot_radius), structure=np.ones((3, 3), bool))[1])

    @property
    def navigable(self) -> np.ndarray:
        """Where the robot centre may stand (Habitat navmesh analogue)."""
        return self.clearance_mask(self.robot_radius)

    @cached_property
    def human_navigable(self) -> np.ndarray:
        """Where a human centre may stand; humans are 0.3 m wide, so they avoid the same walls."""
        return self.clearance_mask(HUMAN_RADIUS) & self.navigable

    @cached_property
    def free_skip(self) -> np.ndarray:
        """Chessboard distance (cells) from each cell to the nearest cell of another height.

        For free cells that is the distance to the nearest obstacle; inside furniture, to the
        block's edge. The renderer's rays jump across such uniform squares (the map border
        counts as another height).
        """
        padded = np.pad(self.height, 1, constant_values=-1.0)
        core = padded[1:-1, 1:-1]
        edge = np.zeros(core.shape, dtype=bool)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                if di or dj:
                    edge |= padded[1 + di : padded.shape[0] - 1 + di, 1 + dj : padded.shape[1] - 1 + dj] != core
        return (ndimage.distance_transform_cdt(~edge, metric="chessboard") + 1).astype(np.int32)

    @cached_property
    def navigable_area(self) -> float:
        return float(self.navigable.sum()) * self.resolution**2

    DERIVED_GRIDS = ("navigable", "human_navigable", "free_skip")
    """The grids worth keeping on disk for a large map (``huma.sim.gridcache``)."""

    def derived_grids(self) -> dict[str, np.ndarray]:
        """The scene's derived grids by name (computed now if need be)."""
        return {name: getattr(self, name) for name in self.DERIVED_GRIDS}

    def adopt_derived_grids(self, grids: dict[str, np.ndarray]) -> None:
        """Use ``grids`` (``derived_grids`` of this same grid, e.g. read from a cache) instead of
        computing them."""
        self._fields[("clearance", round(self.robot_radius, 4))] = grids["navigable"]
        self.__dict__["human_navigable"] = grids["human_navigable"]
        self.__dict__["free_skip"] = grids["free_skip"]

    def is_navigable(self, xy, mask: np.ndarray | None = None) -> bool:
        mask = self.navigable if mask is None else mask
        i, j = self.world_to_cell(xy)
        rows, cols = mask.shape
        return 0 <= i < rows and 0 <= j < cols and bool(mask[i, j])

    # ---------------------------------------------------------------- geodesics
    def geodesic_field(self, goal_xy, reach: float = np.inf, anchor_xy=None) -> geodesic.GeodesicField:
        """Fast-marching distance to ``goal_xy`` over the navigable area, cached per goal.

        Where finite the values are exactly those of the whole map's field; they are finite at
        least wherever the distance is at most ``reach`` (m) or, with an ``anchor_xy``, wherever
        the distance plus the straight distance to the anchor is at most ``reach``; +inf beyond.
        A finite ``reach`` marches only a window around the goal (an ellipse towards the anchor),
        so a new goal on a building-scale map costs what its neighbourhood costs
        (``geodesic.distance_field``). A cached field that covers the request serves it.
        """
        key = (round(float(goal_xy[0]), 4), round(float(goal_xy[1]), 4))
        anchor = None if anchor_xy is None else (round(float(anchor_xy[0]), 4), round(float(anchor_xy[1]), 4))
        reach = self.whole_map_reach(reach)
        if not np.isfinite(reach):
            anchor = None  # the whole map's field: no window to bound
        cached = self._goal_fields.get(key)
        if cached is not None and cached[0] >= reach and cached[1] in (None, anchor):
            return cached[2]
        marched = geodesic.distance_field(self.navigable, self.resolution, self.origin,
                                          np.asarray(goal_xy, dtype=float), reach,
                                          None if anchor is None else np.asarray(anchor_xy, dtype=float))
        self._goal_fields.pop(key, None)
        self._goal_fields[key] = (reach, anchor, marched)
        while len(self._goal_fields) > 1 and sum(f[2].nbytes for f in self._goal_fields.values()) > self.field_cache_bytes:
            del self._goal_fields[next(iter(self._goal_fields))]
        return marched

    def whole_map_reach(self, reach: float) -> float:
        """``reach``, or inf once its window would span the whole grid (then the field is unbounded)."""
        return np.inf if reach >= np.hypot(*self.shape) * self.resolution else float(reach)

    def geodesic_distance(self, a_xy, b_xy) -> float:
        """Geodesic distance from ``a_xy`` to ``b_xy`` (inf when unreachable)."""
        return self.geodesic_field(b_xy).sample(a_xy[0], a_xy[1])

    def shortest_path(self, a_xy, b_xy, mask: np.ndarray | None = None) -> np.ndarray:
        """Path corners from ``a_xy`` to ``b_xy`` over ``mask`` (default: the navigable area).

        Cached on the scene's own masks (read-only arrays, up to 4,096 paths): every reset of an episode plans
        the same human paths again, and the grid A* is most of a reset's time.
        """
        mask = self.navigable if mask is None else mask
        a, b = np.asarray(a_xy, dtype=float), np.asarray(b_xy, dtype=float)
        if mask is not self.navigable and mask is not self.human_navigable:  # a caller's own mask
            return geodesic.grid_path(mask, self.resolution, self.origin, a, b)
        key = (id(mask), a[0], a[1], b[0], b[1])
        if key not in self._paths:
            if len(self._paths) >= 4096:
                self._paths.clear()
            if "astar" not in self._fields:
                self._fields["astar"] = geodesic.AStarScratch(self.shape)
            path = geodesic.grid_path(mask, self.resolution, self.origin, a, b, self._fields["astar"])
            path.flags.writeable = False
            self._paths[key] = path
        return self._paths[key]

    def sample_navigable(self, rng: np.random.Generator, mask: np.ndarray | None = None) -> np.ndarray:
        """A uniformly random point inside a random navigable cell."""
        mask = self.navigable if mask is None else mask
        cells = self._cells(mask)
        i, j = cells[rng.integers(len(cells))]
        jitter = (rng.random(2) - 0.5) * 0.5 * self.resolution
        return self.cell_to_world(i, j) + jitter

    def _cells(self, mask: np.ndarray) -> np.ndarray:
        key = ("cells", id(mask))
        if key not in self._fields:
            self._fields[key] = np.argwhere(mask)
        return self._fields[key]


def largest_component(mask: np.ndarray) -> np.ndarray:
    """The largest 8-connected component of a boolean mask (empty mask stays empty)."""
    labels, count = ndimage.label(mask, structure=np.ones((3, 3), dtype=bool))
    if count == 0:
        return np.zeros_like(mask, dtype=bool)
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    return labels == int(np.argmax(sizes))
