"""The optimistic explorer: the teacher planning on the map it has seen, unseen space assumed free.

The ``teacher`` plans on the whole floor plan, so it may turn towards a door the robot has
never seen, which a student that sees only depth cannot explain. The explorer gives labels that
follow from what the robot has observed: it keeps the obstacles its depth camera has shown it
this episode (a 2-D ray cast over the camera's field of view, one ray per image column, up to its
range; obstacles lower than the camera do not block the view), assumes every unseen cell is free,
and runs the teacher's social planner on that belief map: the free-space assumption of planning
in unknown terrain (Koenig & Likhachev, D* Lite). It still knows where the people are and where
they walk, like the teacher. As a BC expert it did not beat the teacher: on the RL policy's own
trajectories the two agree on 93–97 % of the steps (docs/rl-experiments.md).

Re-planning the belief's geodesic field costs a clearance transform and a fast-marching pass
(10–50 ms on a 5 cm grid), so it is redone only when a newly seen obstacle, grown by the robot
radius, touches the steepest-descent path from the robot to the goal, the only change that can
alter where the robot heads.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numba import njit

from huma.actions import Action
from huma.policies.teacher import TeacherConfig, TeacherPolicy
from huma.sim.route import PATH_CHECK_CELLS, path_touches
from huma.sim.scene import Scene

NEARBY_M = 0.6  # obstacles this close are known in every direction (see ``sense_nearby``)


@njit(cache=True)
def observe_obstacles(height, res, ox, oy, x, y, yaw, hfov, n_rays, max_range, eye_height, known, fresh):
    """Mark the obstacle cells visible from (x, y, yaw) in ``known``; newly seen ones also in
    ``fresh``. Returns how many are new. Rays march at a quarter cell; a cell at least
    ``eye_height`` tall ends the ray (it hides what lies behind), lower furniture does not."""
    rows, cols = height.shape
    step = 0.25 * res
    n_new = 0
    for r in range(n_rays):
        # pinhole columns: equal steps in the image plane, not in angle
        u = (2.0 * (r + 0.5) / n_rays - 1.0) * math.tan(0.5 * hfov)
        a = yaw - math.atan(u)
        dx, dy = math.cos(a), math.sin(a)
        t = 0.0
        while t < max_range:
            t += step
            j = int(math.floor((x + t * dx - ox) / res))
            i = int(math.floor((y + t * dy - oy) / res))
            if i < 0 or j < 0 or i >= rows or j >= cols:
                break
            h = height[i, j]
            if h > 0.0:
                if not known[i, j]:
                    known[i, j] = True
                    fresh[i, j] = True
                    n_new += 1
                if h >= eye_height:
                    break
    return n_new


@njit(cache=True)
def sense_nearby(height, res, ox, oy, x, y, radius, known, fresh):
    """Mark every obstacle cell within ``radius`` of (x, y), in all directions; returns how many
    are new. The camera sees 90°, but the robot has passed the walls beside it, and a wall it
    cannot see would otherwise block it for good while its belief says the way is free."""
    rows, cols = height.shape
    ci = int(math.floor((y - oy) / res))
    cj = int(math.floor((x - ox) / res))
    k = int(math.ceil(radius / res))
    n_new = 0
    for i in range(max(0, ci - k), min(rows, ci + k + 1)):
        for j in range(max(0, cj - k), min(cols, cj + k + 1)):
            if height[i, j] > 0.0 and not known[i, j] and (i - ci) ** 2 + (j - cj) ** 2 <= k * k:
                known[i, j] = True
                fresh[i, j] = True
                n_new += 1
    return n_new


class ExplorerPolicy(TeacherPolicy):
    """The ``explorer`` policy: :class:`TeacherPolicy` on the belief map of what depth has shown."""

    name = "explorer"

    def __init__(self, config: TeacherConfig | None = None, **overrides):
        # time to the goal counts (``TeacherConfig.w_arrive``): the explorer often ends its
        # search beside the goal at an angle, where turning in place is nearly as cheap as going in
        super().__init__(config or TeacherConfig(**{"w_arrive": 0.5, **overrides}))

    def reset(self, env_info: dict) -> None:
        super().reset(env_info)
        self._scene: Scene | None = None
        self._known: np.ndarray | None = None
        self._fresh: np.ndarray | None = None
        self._belief: Scene | None = None
        self.replans = 0

    def belief_scene(self, state) -> Scene:
        """The belief map after looking from the robot's current pose (re-planned when needed)."""
        s = state.scene
        if self._scene is not s:
            self._scene, self._belief = s, None
            self._known = np.zeros(s.shape, bool)
            self._fresh = np.zeros(s.shape, bool)
        cam = state.config.camera
        x, y = float(state.robot_position[0]), float(state.robot_position[1])
        n_new = observe_obstacles(
            s.height, s.resolution, s.origin[0], s.origin[1], x, y, float(state.robot_yaw),
            math.radians(cam.hfov_deg), cam.width, cam.max_depth, cam.height_m, self._known, self._fresh,
        ) + sense_nearby(s.height, s.resolution, s.origin[0], s.origin[1], x, y, NEARBY_M, self._known, self._fresh)
        belief_field = None if self._belief is None else self._belief.geodesic_field(state.goal_position)
        if belief_field is None or (n_new and path_touches(
            belief_field.values, belief_field.row0, belief_field.col0, self._fresh, s.resolution, s.origin[0],
            s.origin[1], x, y, s.robot_radius + s.resolution, PATH_CHECK_CELLS,
        )):
            height = np.where(self._known, s.height, 0.0)
            self._belief = Scene(height, s.resolution, s.origin, s.ceiling_height, f"{s.name}:belief", s.robot_radius)
            self._fresh[:] = False
            self.replans += 1
        return self._belief

    def act(self, obs: dict, info: dict) -> Action:
        state = info["world"]
        # stopping still reads the true geodesic distance: near the goal it is the straight line
        belief = replace(state, scene=self.belief_scene(state), goal_field=None)  # the field of the belief map
        return super().act(obs, {**info, "world": belief})
