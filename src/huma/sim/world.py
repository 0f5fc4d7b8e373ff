"""The simulation state and its one clock: robot, crowd, collisions, metrics and reward.

``World.step(action)`` moves the robot by one discrete action, then the crowd by one control
period ``dt`` (Habitat's order: the agent acts, then the humans move within the same sim step).
``World.hold(seconds)`` lets the crowd move while the robot stands still, step by step, so a slow
VLM costs simulated time and every held step counts for the metrics like a PAUSE.

Episode end: a human collision (failure), STOP (success when the geodesic goal distance is below
0.2 m; otherwise the episode ends only when ``stop_ends_episode``), or ``max_steps``. There is no
stop latch: a STOP counts only in the step it is called.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numba import njit

from huma.actions import Action
from huma.sim.config import WorldConfig
from huma.sim.metrics import EpisodeMetrics, local_geodesic, local_geodesic_patch
from huma.sim.social import SocialTrace
from huma.sim.rewards import social_reward
from huma.sim import geodesic
from huma.sim.crowd import make_crowd
from huma.sim.episodes import Episode, wrap_angle
from huma.sim.render import render, render_depth, shade_rgb
from huma.sim.route import route_from_field
from huma.sim.scene import Scene

FUTURE_HUMANS, FUTURE_POINTS, FUTURE_PAD = 6, 5, -100.0
NO_HUMAN_DISTANCE = 100.0
GOAL_FIELD_MARGIN_M = 3.0
"""How far (m) around the robot the goal field stays exact: more than the teacher's 2 m rollouts
(the route sensor and A* only walk down the field), so every value they read is the whole map's
(``World._cover_robot``)."""
GOAL_FIELD_SLACK_M = 1.0
"""Room (m) the first goal field leaves beyond the episode's stored start distance, which can
differ a little from the field's own value at the start (another grid, another navmesh)."""


def first_goal_field(scene: Scene, episode: Episode) -> tuple[geodesic.GeodesicField, float]:
    """The goal field a new episode starts with, and its reach: anchored at the start, reaching
    ``GOAL_FIELD_MARGIN_M`` twice (and ``GOAL_FIELD_SLACK_M``) beyond the stored start distance
    (``World._cover_robot`` grows it when the robot needs more)."""
    start = np.asarray(episode.start_position, dtype=np.float64)
    goal = np.asarray(episode.goal_position, dtype=np.float64)
    start_distance = episode.geodesic_distance
    if not np.isfinite(start_distance):
        start_distance = float(np.hypot(*(goal - start)))
    reach = scene.whole_map_reach(start_distance + 2 * GOAL_FIELD_MARGIN_M + GOAL_FIELD_SLACK_M)
    return scene.geodesic_field(goal, reach, start), reach


def reachable(scene: Scene, episode: Episode) -> bool:
    """Whether the episode's goal is reachable from its start on the navigable area.

    A finite value at the start on the episode's first goal field (``first_goal_field``) is the
    whole map's, so on a building-scale map this costs what a reset costs, and the reset then
    finds the field in the scene's cache. Only when that field does not reach the start (a stored
    distance far too short, or no path) is the whole map marched.
    """
    field, _ = first_goal_field(scene, episode)
    start = episode.start_position
    if np.isfinite(field.sample(start[0], start[1])):
        return True
    return bool(np.isfinite(scene.geodesic_distance(start, episode.goal_position)))


@njit(cache=True)
def segment_clear(mask, res, ox, oy, x0, y0, x1, y1) -> bool:
    """True when every point of the segment lies in a True cell of ``mask`` (half-cell sampling)."""
    length = np.hypot(x1 - x0, y1 - y0)
    n = int(np.ceil(length / (0.5 * res))) + 1
    rows, cols = mask.shape
    for k in range(n + 1):
        t = k / n
        j = int(np.floor((x0 + (x1 - x0) * t - ox) / res))
        i = int(np.floor((y0 + (y1 - y0) * t - oy) / res))
        if i < 0 or j < 0 or i >= rows or j >= cols or not mask[i, j]:
            return False
    return True


@dataclass(eq=False)
class WorldState:
    """A read-only snapshot for privileged planners (A*, ORCA, the teacher)."""

    scene: Scene
    config: WorldConfig
    robot_position: np.ndarray
    robot_yaw: float
    robot_velocity: np.ndarray
    goal_position: np.ndarray
    human_positions: np.ndarray
    human_velocities: np.ndarray
    human_paths: list[np.ndarray] = field(default_factory=list)
    human_speeds: np.ndarray | None = None
    time: float = 0.0
    steps: int = 0
    goal_field: geodesic.GeodesicField | None = None
    """The world's geodesic field to the goal (exact where finite, finite around the robot);
    None: ask ``scene.geodesic_field``."""


@dataclass
class StepResult:
    reward: float
    done: bool
    reward_terms: dict


class World:
    """One episode's simulation: ``reset()`` then ``step(action)`` until ``done``."""

    def __init__(self, scene: Scene, episode: Episode, config: WorldConfig | None = None, seed: int = 0):
        self.scene = scene
        self.episode = episode
        self.config = config or WorldConfig()
        self.seed = seed
        self.reset()

    # ------------------------------------------------------------------ lifecycle
    def reset(self) -> None:
        cfg = self.config
        self.rng = np.random.default_rng(self.seed)
        self.robot_position = np.array(self.episode.start_position, dtype=np.float64)
        self.robot_yaw = float(self.episode.start_yaw)
        self.robot_velocity = np.zeros(2)
        self.goal = np.array(self.episode.goal_position, dtype=np.float64)
        self._field_anchor = self.robot_position.copy()
        self.goal_field, self._field_reach = first_goal_field(self.scene, self.episode)
        crowd_config = cfg.crowd
        if self.episode.extra.get("crowd") == "replay" and crowd_config.model != "replay":
            crowd_config = replace(crowd_config, model="replay")  # a replay episode names its crowd
        self.crowd = make_crowd(crowd_config, cfg.step)
        self.crowd.episode = self.episode  # the replay crowd reads its tracks from the episode
        self.crowd.reset(self.scene, list(self.episode.humans), self.rng)
        self.time = 0.0
        self.done = False
        self.last_action = None
        self._paths = None
        self._psc_cache = None
        shortest = self.episode.geodesic_distance
        if not np.isfinite(shortest):
            shortest = self.geodesic_to_goal()
        trace = SocialTrace(cfg.step.dt, cfg.human_collision_distance, tuple(self.goal))
        self.metrics = EpisodeMetrics(shortest=shortest, human_num=self.episode.human_num, psc_radius=cfg.psc_radius,
                                      trace=trace)
        self._record_trace()
        self._geo = self.geodesic_to_goal()
        self.online_route = None
        if cfg.route == "online":
            from huma.sim.online_map import OnlineRoute

            self.online_route = OnlineRoute(cfg.camera, self.goal, self.robot_position, cfg.robot_radius)

    # ------------------------------------------------------------------ queries
    def geodesic_to_goal(self) -> float:
        """Falcon's distance-to-goal: geodesic from the robot base; inf/NaN becomes 100."""
        d = self._cover_robot()
        return float(d) if np.isfinite(d) else 100.0

    def _cover_robot(self) -> float:
        """The robot's geodesic goal distance, after growing the goal field's reach (doubling it,
        up to the whole map) until every point within ``GOAL_FIELD_MARGIN_M`` of the robot is
        inside it.

        The field is computed around the goal and the episode's start only (``Scene.geodesic_field``
        with the start as anchor: exact where the goal distance plus the distance to the start is
        at most the reach). A point ``y`` within ``m`` of the robot at ``p`` has
        ``geo(y) + |y - start| <= geo(p) + |p - start| + 2 m``, so the test below keeps every value
        the world, the route sensor and the policies read equal to the whole map's, and results do
        not depend on the window.
        """
        s = self.scene
        while True:
            d = self.goal_field.sample(self.robot_position[0], self.robot_position[1])
            away = float(np.hypot(*(self.robot_position - self._field_anchor)))
            if (np.isfinite(d) and d + away + 2 * GOAL_FIELD_MARGIN_M <= self._field_reach) \
                    or not np.isfinite(self._field_reach):
                return d
            self._field_reach = s.whole_map_reach(2 * self._field_reach)
            self.goal_field = s.geodesic_field(self.goal, self._field_reach, self._field_anchor)

    def human_distances(self) -> np.ndarray:
        if len(self.crowd.positions) == 0:
            return np.zeros(0)
        return np.linalg.norm(self.crowd.positions - self.robot_position, axis=1)

    def pointgoal(self) -> np.ndarray:
        """[distance, angle]: Euclidean goal distance and bearing, positive to the left."""
        delta = self.goal - self.robot_position
        return np.array(
            [np.hypot(*delta), wrap_angle(math.atan2(delta[1], delta[0]) - self.robot_yaw)], dtype=np.float32
        )

    # ------------------------------------------------------------------ dynamics
    def _move_robot(self, action: Action) -> tuple[float, bool]:
        dist, turn = self.config.step.motion(action)
        if turn:
            self.robot_yaw = wrap_angle(self.robot_yaw + turn)
            return 0.0, False
        if not dist:
            return 0.0, False
        start = self.robot_position
        delta = dist * np.array([math.cos(self.robot_yaw), math.sin(self.robot_yaw)])
        s = self.scene
        mask = s.navigable
        candidates = [delta]
        if self.config.collision_mode == "slide":
            # slide along the blocking obstacle: keep the larger axis-aligned component first
            axes = [np.array([delta[0], 0.0]), np.array([0.0, delta[1]])]
            axes.sort(key=lambda v: -abs(v).sum())
            candidates += axes
        for k, d in enumerate(candidates):
            end = start + d
            if segment_clear(mask, s.resolution, s.origin[0], s.origin[1], start[0], start[1], end[0], end[1]):
                self.robot_position = end
                return float(np.hypot(*d)), k > 0
        return 0.0, True

    def step(self, action) -> StepResult:
        """Apply one action, advance the crowd by ``dt``, update metrics; returns the reward."""
        if self.done:
            raise RuntimeError("step() called on a finished episode; call reset()")
        action = Action(int(action))
        cfg = self.config
        before = self.robot_position.copy()
        displacement, wall_collision = self._move_robot(action)
        self.robot_velocity = (self.robot_position - before) / cfg.step.dt
        self.crowd.step(cfg.step.dt, self.robot_position, self.robot_velocity)
        self.time += cfg.step.dt
        self.last_action = action

        euclid = self.human_distances()
        human_collision = bool((euclid < cfg.human_collision_distance).any())
        geo_before, geo_after = self._geo, self.geodesic_to_goal()
        self._geo = geo_after
        stop = action == Action.STOP
        success = stop and geo_after < cfg.success_distance and not human_collision

        psc_d = euclid
        if cfg.psc_distance == "geodesic" and len(euclid) and euclid.min() < cfg.psc_radius:
            psc_d = local_geodesic(self.scene, self.robot_position, self.crowd.positions, cfg.psc_radius,
                                   self._psc_patch())
        m = self.metrics
        m.record_step(displacement, psc_d, wall_collision)
        self._record_trace()
        m.human_collision |= human_collision
        m.stop_called |= stop
        m.success = success

        self._paths = None
        paths = self.future_paths()
        reward, terms = social_reward(
            cfg.reward, geo_before, geo_after, success, human_collision, wall_collision, psc_d,
            self.robot_position, paths, stop=stop,
        )
        self.done = (
            human_collision or success or (stop and cfg.stop_ends_episode) or m.steps >= cfg.max_steps
        )
        return StepResult(reward, self.done, terms)

    def _record_trace(self) -> None:
        """The social metrics' trajectory entry for this moment (``huma.sim.social``)."""
        c = self.crowd
        self.metrics.trace.record(self.robot_position, self.robot_yaw, self.robot_velocity, c.positions, c.velocities)

    def hold(self, seconds: float) -> list[StepResult]:
        """Let ``seconds`` of simulated time pass with the robot standing still (PAUSE steps)."""
        results = []
        n = int(round(seconds / self.config.step.dt))
        for _ in range(n):
            if self.done:
                break
            results.append(self.step(Action.PAUSE))
        return results

    # ------------------------------------------------------------------ sensing
    def render(self, with_rgb: bool | None = None):
        """(depth metres (H, W), rgb uint8 (H, W, 3) or None) from the robot camera."""
        cfg = self.config
        want_rgb = cfg.rgb if with_rgb is None else with_rgb
        args = (cfg.camera, self.robot_position[0], self.robot_position[1], self.robot_yaw,
                self.crowd.positions, cfg.crowd.radius, cfg.crowd.height)
        own = getattr(self.scene, "render", None)  # mesh scenes ray-cast their own triangles
        if own is not None:
            depth, label, shade = own(*args)
        elif want_rgb:
            depth, label, shade = render(self.scene, *args)
        else:
            return render_depth(self.scene, *args), None  # one buffer per pixel instead of three
        return depth, (shade_rgb(depth, label, shade, cfg.camera.max_depth) if want_rgb else None)

    def observe(self) -> dict:
        """The policy's observation (see docs/architecture.md)."""
        depth, rgb = self.render()
        euclid = self.human_distances()
        obs = {
            "depth": (depth / self.config.camera.max_depth)[..., None].astype(np.float32),
            "pointgoal": self.pointgoal(),
            "closest_human": np.array([min(euclid.min(), NO_HUMAN_DISTANCE) if len(euclid) else NO_HUMAN_DISTANCE], dtype=np.float32),
        }
        if self.config.route != "none":
            obs["route"] = self.route(depth)
        if rgb is not None:
            obs["rgb"] = rgb
        return obs

    def route(self, depth: np.ndarray) -> np.ndarray:
        """The ``route`` observation from the configured source (``WorldConfig.route``)."""
        if self.config.route == "online":
            return self.online_route.observe(depth, self.robot_position, self.robot_yaw)
        vector, _ = route_from_field(self.goal_field, self.goal, self.robot_position, self.robot_yaw)
        return vector

    def _psc_patch(self) -> geodesic.GeodesicField:
        """The PSC metric's local geodesic field around the robot, kept while the robot stands
        still: most steps near people are turns, and the field is most of such a step's time."""
        key = (float(self.robot_position[0]), float(self.robot_position[1]))
        if self._psc_cache is None or self._psc_cache[0] != key:
            self._psc_cache = (key, local_geodesic_patch(self.scene, self.robot_position, self.config.psc_radius))
        return self._psc_cache[1]

    def future_paths(self) -> list[np.ndarray]:
        """Each human's current position and next path corners (5 points at most), this step."""
        if self._paths is None:
            self._paths = [self.crowd.future_path(i) for i in range(len(self.crowd.positions))]
        return self._paths

    def future_relative(self) -> np.ndarray:
        """Falcon's oracle future-trajectory sensor: (6, 5, 2) path corners in the robot frame.

        Corner 0 is the human's current position; short paths repeat their last corner; missing
        humans are padded with -100.
        """
        out = np.full((FUTURE_HUMANS, FUTURE_POINTS, 2), FUTURE_PAD, dtype=np.float32)
        k = min(len(self.crowd.positions), FUTURE_HUMANS)
        if k == 0:
            return out
        pts = np.empty((k, FUTURE_POINTS, 2))
        for i, path in enumerate(self.future_paths()[:k]):
            pts[i, : len(path)] = path
            pts[i, len(path) :] = path[-1]
        rel = pts - self.robot_position
        c, s = math.cos(self.robot_yaw), math.sin(self.robot_yaw)
        out[:k, :, 0] = c * rel[..., 0] + s * rel[..., 1]
        out[:k, :, 1] = -s * rel[..., 0] + c * rel[..., 1]
        return out

    def privileged(self) -> dict:
        return {
            "human_num": len(self.crowd.positions),
            "human_positions": self.crowd.positions.copy(),
            "human_velocities": self.crowd.velocities.copy(),
            "human_future": self.future_relative(),
            "robot_position": self.robot_position.copy(),
            "robot_yaw": self.robot_yaw,
            "goal_position": self.goal.copy(),
            "geodesic_to_goal": self._geo,
            "time": self.time,
        }

    def state(self) -> WorldState:
        return WorldState(
            scene=self.scene,
            config=self.config,
            robot_position=self.robot_position.copy(),
            robot_yaw=self.robot_yaw,
            robot_velocity=self.robot_velocity.copy(),
            goal_position=self.goal.copy(),
            human_positions=self.crowd.positions.copy(),
            human_velocities=self.crowd.velocities.copy(),
            human_paths=[self.crowd.future_path(i, max_points=64) for i in range(len(self.crowd.positions))],
            human_speeds=np.asarray(getattr(self.crowd, "speeds", np.zeros(len(self.crowd.positions)))).copy(),
            time=self.time,
            steps=self.metrics.steps,
            goal_field=self.goal_field,
        )
