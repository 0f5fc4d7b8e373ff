"""Episode generation following Falcon's rules, with the choices written down.

* **Start and goal**: uniform on the navigable area; the geodesic start-goal distance lies in
  ``distance_range`` (default 4–15 m, shrunk on small maps to 20–80 % of the largest distance
  reachable from the start), as Habitat PointNav stores and bounds it.
* **Human count** from the navigable area, as the Social-HM3D generator scripts do:
  < 20 m² → 1, < 40 → 2, < 60 → 3, < 80 → 4, < 100 → 5, else 6 (``max_humans`` caps it);
  on failure we retry with one human fewer. The ``dense`` preset (``density="dense"``, for
  corridors and lobbies) gives ``dense_people_per_10m2`` people per 10 m² of human-navigable
  floor instead, capped only by :func:`human_capacity` (docs/simulator.md, "Dense crowds").
* **Human starts** on the human-navigable area, ≥ 2.5 m from the robot start, ≥ 1.5 m from each
  other and ≥ 1 m from the goal; yaw uniform in [0, 2π).
* **Waypoints**: two per human, reachable from its start (same connected island), each 2–10 m
  from the previous point. With probability ``cross_probability`` the first waypoint lies near the
  robot's shortest path, so people cross the robot's way (Falcon puts waypoints near scene
  objects, which in homes concentrates people on the same corridors). People stand still at
  their last waypoint for the rest of the episode (as in Falcon), so the last waypoint must have
  ``final_clearance`` (1 m) of free floor around it: nobody parks in a door or a corridor and
  seals the goal off for good.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from huma.errors import HumaError
from huma.sim.episodes import Episode, HumanSpec, scene_seed_key
from huma.sim.scene import Scene


@dataclass(frozen=True)
class GeneratorConfig:
    distance_range: tuple[float, float] = (4.0, 15.0)
    max_humans: int = 6
    human_count: int | None = None  # fixed count instead of the area rule
    density: str = "falcon"
    """The human-count rule when ``human_count`` is None: one of :data:`DENSITIES` (``falcon``: Falcon's
    area rule, at most ``max_humans``; ``dense``: ``dense_people_per_10m2``, capped by :func:`human_capacity`)."""
    dense_people_per_10m2: float = 2.0
    """People per 10 m² of human-navigable floor under ``density="dense"``: one person per 5 m², about three
    times Falcon's rule on an office layout (which gives 6 people from 100 m² on)."""
    min_robot_separation: float = 2.5
    min_human_separation: float = 1.5
    min_goal_separation: float = 1.0
    waypoint_range: tuple[float, float] = (2.0, 10.0)
    cross_probability: float = 0.5
    final_clearance: float = 1.0
    max_tries: int = 200
    shrink_small_scenes: bool = True
    """On a scene too small for ``distance_range`` (its longest distance from the start is below
    the top), draw from 20-80 % of that distance instead; False honours the range or fails saying why."""
    local_waypoints_above_m2: float = 400.0
    """On a map with more human-navigable floor than this (m²; procedural layouts have at most 300), a
    waypoint that the draws over the whole map miss is drawn near the previous point, with room on any
    island (few whole-map draws land within ``waypoint_range`` there); smaller maps draw as before."""

    def __post_init__(self) -> None:
        if self.density not in DENSITIES:
            raise HumaError(f"density must be one of {', '.join(DENSITIES)}, got {self.density!r}")
        if self.human_count is not None and self.density != "falcon":
            raise HumaError(f"a fixed human count ({self.human_count}) and density {self.density!r} both set "
                            "the number of people: give one")
        if not self.dense_people_per_10m2 > 0:
            raise HumaError(f"dense_people_per_10m2 must be > 0, got {self.dense_people_per_10m2}")


DENSITIES = ("falcon", "dense")
"""The human-count presets of :class:`GeneratorConfig` (``huma episodes generate --density``)."""


def _pt(xy) -> tuple[float, float]:
    return (float(xy[0]), float(xy[1]))


def humans_for_area(area_m2: float) -> int:
    """Falcon-style human count from the navigable area."""
    for limit, count in ((20, 1), (40, 2), (60, 3), (80, 4), (100, 5)):
        if area_m2 < limit:
            return count
    return 6


class EpisodeGenerator:
    """Draws episodes in one scene from a seeded generator."""

    def __init__(self, scene: Scene, scene_id: str, config: GeneratorConfig | None = None):
        self.scene = scene
        self.scene_id = scene_id
        self.config = config or GeneratorConfig()
        labels, _ = ndimage.label(scene.human_navigable, structure=np.ones((3, 3), bool))
        self.human_islands = labels
        self.nav_cells = np.argwhere(scene.navigable)
        self.human_cells = np.argwhere(scene.human_navigable)
        if len(self.nav_cells) == 0:
            raise HumaError(f"{scene.name}: no navigable area for a robot of radius {scene.robot_radius} m")

    def _cell_point(self, cells: np.ndarray, rng) -> np.ndarray:
        i, j = cells[rng.integers(len(cells))]
        return self.scene.cell_to_world(i, j)

    def _start_goal(self, rng):
        s = self.scene
        lo, hi = self.config.distance_range
        longest = 0.0
        for _ in range(self.config.max_tries):
            start = self._cell_point(self.nav_cells, rng)
            # a field reaching 1 m past the range is exact up to it and says whether the scene is
            # small (its farthest cell within the range) as the whole field would
            field = s.geodesic_field(start, hi + 1.0)
            values, navigable = field.values, s.navigable[field.window]
            finite = values[np.isfinite(values) & navigable]
            if len(finite) < 10:
                continue
            top = float(finite.max())
            longest = max(longest, top)
            small = top <= hi and self.config.shrink_small_scenes
            lo_e, hi_e = (0.2 * top, 0.8 * top) if small else (lo, hi)
            ok = np.argwhere(navigable & (values >= lo_e) & (values <= hi_e))
            if len(ok) == 0:
                continue
            k, l = ok[rng.integers(len(ok))]
            goal = s.cell_to_world(field.row0 + k, field.col0 + l)
            return start, goal, float(values[k, l])
        why = f"the longest geodesic distance found on its navigable area is {longest:.1f} m"
        islands = s.island_count()
        if islands > 1:
            why += (f"; the map has {islands} separate areas and only the largest is navigable (Habitat's navmesh "
                    "rule), so join them in the map or ask for shorter distances")
        raise HumaError(f"{s.name}: could not find a start and goal {lo:g}-{hi:g} m apart after "
                        f"{self.config.max_tries} tries: {why}")

    def _island(self, xy) -> int:
        i, j = self.scene.world_to_cell(xy)
        return int(self.human_islands[i, j])

    def _human(self, rng, start, goal, path, placed) -> HumanSpec | None:
        c = self.config
        for _ in range(50):
            p = self._cell_point(self.human_cells, rng)
            if np.hypot(*(p - start)) < c.min_robot_separation or np.hypot(*(p - goal)) < c.min_goal_separation:
                continue
            if any(np.hypot(*(p - q)) < c.min_human_separation for q in placed):
                continue
            island = self._island(p)
            wps = []
            prev = p
            for k in range(2):
                wp = self._waypoint(rng, prev, island, path if k == 0 else None, final=k == 1)
                if wp is None:
                    break
                wps.append(wp)
                prev = wp
            if len(wps) == 2:
                return HumanSpec(_pt(p), float(rng.uniform(0, 2 * math.pi)), tuple(_pt(w) for w in wps))
        return None

    def _waypoint(self, rng, prev, island, robot_path, final: bool = False):
        """A waypoint ``waypoint_range`` from ``prev``, the last one with ``final_clearance`` around it.

        Drawn from the whole human-navigable area with room in the largest roomy area first; when
        that fails on a large map (``local_waypoints_above_m2``: few draws land in range there, and
        the largest roomy area may be one far-off room), from the cells within reach of ``prev``
        with room on any island.
        """
        c = self.config
        roomy = self.scene.clearance_mask(c.final_clearance) if final else None
        wp = self._draw_waypoint(rng, prev, island, robot_path, self.human_cells, roomy)
        if wp is None and len(self.human_cells) * self.scene.resolution**2 > c.local_waypoints_above_m2:
            roomy = self.scene.clear_of_obstacles(c.final_clearance) if final else None
            wp = self._draw_waypoint(rng, prev, island, robot_path, self._cells_near(prev, c.waypoint_range[1]), roomy)
        return wp

    def _cells_near(self, xy, reach: float) -> np.ndarray:
        """Human-navigable cells in the square of half-side ``reach`` around ``xy``."""
        i, j = self.scene.world_to_cell(xy)
        r = int(math.ceil(reach / self.scene.resolution))
        i0, j0 = max(i - r, 0), max(j - r, 0)
        return np.argwhere(self.scene.human_navigable[i0:i + r + 1, j0:j + r + 1]) + (i0, j0)

    def _draw_waypoint(self, rng, prev, island, robot_path, cells, roomy):
        lo, hi = self.config.waypoint_range
        for _ in range(50):
            if robot_path is not None and len(robot_path) >= 2 and rng.random() < self.config.cross_probability:
                seg = rng.integers(len(robot_path) - 1)
                t = rng.random()
                q = robot_path[seg] * (1 - t) + robot_path[seg + 1] * t + rng.normal(scale=0.5, size=2)
            else:
                q = self._cell_point(cells, rng)
            if not self.scene.is_navigable(q, self.scene.human_navigable) or self._island(q) != island:
                continue
            if roomy is not None and not self.scene.is_navigable(q, roomy):
                continue
            if lo <= np.hypot(*(q - prev)) <= hi:
                return q
        return None

    def episode(self, rng: np.random.Generator, episode_id: str) -> Episode:
        start, goal, geo = self._start_goal(rng)
        c = self.config
        want = wanted_humans(self.scene, c)
        path = self.scene.shortest_path(start, goal)
        while True:
            placed, humans = [], []
            for _ in range(want):
                h = self._human(rng, start, goal, path, placed)
                if h is None:
                    break
                humans.append(h)
                placed.append(np.array(h.start))
            if len(humans) == want or want == 0:
                break
            want -= 1  # Falcon's generator retries with fewer humans
        delta = goal - start
        extra = {"euclidean_distance": float(np.hypot(*delta))}
        if c.human_count is None and c.density == "dense":
            extra["people_per_10m2"] = c.dense_people_per_10m2
        return Episode(
            episode_id=episode_id,
            scene_id=self.scene_id,
            start_position=_pt(start),
            start_yaw=float(rng.uniform(-math.pi, math.pi)),
            goal_position=_pt(goal),
            geodesic_distance=geo,
            humans=tuple(humans),
            extra=extra,
        )


def human_capacity(scene: Scene, config: GeneratorConfig) -> int:
    """The most people the human-navigable area can hold ``min_human_separation`` apart: the area
    over the cell of one person in the densest (hexagonal) packing, sqrt(3)/2 · separation²."""
    area = float(scene.human_navigable.sum()) * scene.resolution**2
    return int(area / (math.sqrt(3) / 2 * config.min_human_separation**2))


def wanted_humans(scene: Scene, config: GeneratorConfig) -> int:
    """How many people an episode in ``scene`` asks for (the generator retries with fewer on failure)."""
    if config.human_count is not None:
        return min(config.human_count, config.max_humans)
    if config.density == "dense":
        area = float(scene.human_navigable.sum()) * scene.resolution**2
        return min(round(area / 10 * config.dense_people_per_10m2), human_capacity(scene, config))
    return min(humans_for_area(scene.navigable_area), config.max_humans)


def with_human_count(episode: Episode, count: int, scene: Scene) -> Episode:
    """The episode with exactly ``count`` people (``--humans K``).

    Fewer than stored: the first ``count`` are kept. More: extra people are drawn by the same
    rules from a generator seeded by the episode id, so the result is the same on every run.
    """
    from dataclasses import replace
    import zlib

    if count <= episode.human_num or episode.extra.get("crowd") == "replay":
        return episode.with_humans(min(count, episode.human_num))  # a replay has only its recorded people
    config = GeneratorConfig(max_humans=count)
    capacity = human_capacity(scene, config)
    if count > capacity:
        raise HumaError(f"--humans {count}: {scene.name} can hold at most {capacity} people "
                        f"{config.min_human_separation:g} m apart on its free floor")
    gen = EpisodeGenerator(scene, episode.scene_id, config)
    rng = np.random.default_rng(zlib.crc32(f"{scene_seed_key(episode.scene_id)}|{episode.episode_id}|humans".encode()))
    start, goal = np.array(episode.start_position), np.array(episode.goal_position)
    path = scene.shortest_path(start, goal)
    humans = list(episode.humans)
    placed = [np.array(h.start) for h in humans]
    for _ in range(count - len(humans)):
        h = gen._human(rng, start, goal, path, placed)
        if h is None:
            raise HumaError(f"episode {episode.episode_id}: no room for {count} people in {scene.name}")
        humans.append(h)
        placed.append(np.array(h.start))
    return replace(episode, humans=tuple(humans))


def check_episode(scene: Scene, episode: Episode, source: str = "episode") -> None:
    """Raise a one-line ``InputError`` when a position is off the navigable area or unreachable."""
    from huma.errors import InputError

    src = f"{source} {episode.episode_id}"
    if not scene.is_navigable(episode.start_position):
        raise InputError(src, "start_position", f"on the navigable area of {scene.name}", episode.start_position)
    if not scene.is_navigable(episode.goal_position):
        raise InputError(src, "goals[0].position", f"on the navigable area of {scene.name}", episode.goal_position)
    from huma.sim.world import reachable

    if not reachable(scene, episode):
        raise InputError(src, "goals[0].position", "reachable from start_position", episode.goal_position)
    for i, h in enumerate(episode.humans):
        if not scene.is_navigable(h.start, scene.free):
            raise InputError(src, f"info.human_{i}_waypoint_0_position", "on free floor", h.start)
        for k, wp in enumerate(h.waypoints, start=1):  # off the map, the person would stand still for good
            if not scene.contains(wp):
                raise InputError(src, f"info.human_{i}_waypoint_{k}_position", f"inside the map of {scene.name}", wp)
