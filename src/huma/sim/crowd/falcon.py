"""Falcon's humans: robot-blind waypoint walkers with Gaussian repulsion from each other.

Falcon's ``update_rel_targ_obstacle`` blends the direction to the next path point
(weight 1) with repulsion from every other human that is closer than 2 m and in front
(cosine > 0.5), each weighted ``amp · exp(-d² / 8)`` with ``amp = 8 · max(|Δpos| / 0.25, 0.1)``.
We read ``|Δpos|`` as the human's own displacement per step, so faster walkers swerve harder. A
flipped blend can make a human step backwards, as in Falcon. The robot is ignored entirely.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from huma.sim.crowd.base import WaypointCrowd


@njit(cache=True)
def falcon_step(positions, yaws, paths, lengths, next_corner, speeds, dt, tolerance, repulsion_range,
                mask, res, ox, oy):
    """One control period of Falcon's walkers, in place; returns the new velocities (K, 2).

    Each walker first skips the path corners it has reached (within ``tolerance``), then walks
    ``speed · dt`` along its goal direction blended with the repulsion of people in front.
    Walkers that have passed their last corner stand still.
    """
    k = positions.shape[0]
    old = positions.copy()
    targets = positions.copy()
    active = np.zeros(k, dtype=np.bool_)
    for i in range(k):
        while next_corner[i] < lengths[i] and np.hypot(
            paths[i, next_corner[i], 0] - positions[i, 0], paths[i, next_corner[i], 1] - positions[i, 1]
        ) < tolerance:
            next_corner[i] += 1
        if next_corner[i] < lengths[i]:
            active[i] = True
            targets[i] = paths[i, next_corner[i]]
    step_mean = 0.0
    for i in range(k):
        step_mean += speeds[i] * dt / k
    amp = 8.0 * max(step_mean / 0.25, 0.1)
    rows, cols = mask.shape
    for i in range(k):
        if not active[i]:
            continue
        gx = targets[i, 0] - old[i, 0]
        gy = targets[i, 1] - old[i, 1]
        gn = np.hypot(gx, gy)
        if gn < 1e-9:
            continue
        vx = gx / gn
        vy = gy / gn
        hx = np.cos(yaws[i])
        hy = np.sin(yaws[i])
        for j in range(k):
            if j == i:
                continue
            dx = old[j, 0] - old[i, 0]
            dy = old[j, 1] - old[i, 1]
            d = np.hypot(dx, dy)
            if d >= repulsion_range or d < 1e-9 or (dx * hx + dy * hy) / d <= 0.5:
                continue  # only people in front and within range repel
            w = amp * np.exp(-d * d / 8.0)
            vx -= w * dx / d
            vy -= w * dy / d
        n = np.hypot(vx, vy)
        if n < 1e-9:
            continue
        vx /= n
        vy /= n
        yaws[i] = np.arctan2(vy, vx)
        step = speeds[i] * dt
        # move, else slide along one axis, else stay (walls and furniture)
        for m in range(3):
            x = old[i, 0] + (vx * step if m != 2 else 0.0)
            y = old[i, 1] + (vy * step if m != 1 else 0.0)
            ci = int(np.floor((y - oy) / res))
            cj = int(np.floor((x - ox) / res))
            if 0 <= ci < rows and 0 <= cj < cols and mask[ci, cj]:
                positions[i, 0] = x
                positions[i, 1] = y
                break
    return (positions - old) / dt


class FalconCrowd(WaypointCrowd):
    """The ``falcon`` crowd model (fidelity with the paper's benchmark)."""

    def step(self, dt: float, robot_position: np.ndarray, robot_velocity: np.ndarray) -> None:
        if len(self.positions) == 0:
            return
        s = self.scene
        self.velocities = falcon_step(
            self.positions, self.yaws, self.path_array, self.path_lengths, self.next_corner, self.speeds,
            dt, self.config.waypoint_tolerance, self.config.repulsion_range,
            s.human_navigable, s.resolution, s.origin[0], s.origin[1],
        )
