"""The social navigation reward, in the paper's formula and in Falcon's code variant.

Paper: ``R = R_pointnav − R_scp`` with
``R_pointnav = −β_d·Δd − r_slack + β_succ·I_succ`` and ``R_scp = r_coll + r_prox + r_traj``,
``r_prox = Σ_i β_prox·exp(−d_i)`` for d_i < 2 m and
``r_traj = Σ_{k=t+1..t+H} Σ_i β_traj / (k − t + 1)`` when the robot is within 0.05 m of human i's
predicted position at step k.

Falcon's code (``MultiAgentNavReward``) differs: proximity is ``exp(−d/2)``; the
trajectory term scans each human's path corners from the current one (t = 0, weight 1) and adds
only the first hit per human; both social terms apply only while the goal is farther than 2 m;
the scene-collision penalty applies per step. Coefficients are the task yaml's values.

``wrong_stop`` (huma's, 0 in both variants' defaults) charges a STOP that is not a success.
"""

from __future__ import annotations

import numpy as np

from huma.sim.config import RewardConfig


def social_reward(
    cfg: RewardConfig,
    geodesic_before: float,
    geodesic_after: float,
    success: bool,
    human_collision: bool,
    scene_collision: bool,
    human_distances: np.ndarray,
    robot_xy: np.ndarray,
    future_paths: list[np.ndarray],
    stop: bool = False,
) -> tuple[float, dict]:
    """One step's reward and its terms (each term signed as it enters the sum)."""
    progress = -(geodesic_after - geodesic_before) if np.isfinite(geodesic_before + geodesic_after) else 0.0
    terms = {
        "slack": -cfg.slack,
        "progress": cfg.progress * progress,
        "success": cfg.success if success else 0.0,
        "human_collision": -cfg.human_collision if human_collision else 0.0,
        "scene_collision": -cfg.scene_collision if scene_collision else 0.0,
        "wrong_stop": -cfg.wrong_stop if stop and not success else 0.0,
    }
    near = human_distances[human_distances < cfg.proximity_range]
    r2 = cfg.trajectory_radius**2
    if cfg.variant == "falcon_code":
        gate = geodesic_after > cfg.social_gate_goal_distance
        terms["proximity"] = -cfg.proximity * float(np.exp(-near / 2.0).sum()) if gate else 0.0
        traj = 0.0
        if gate and _any_corner_within(future_paths, robot_xy, r2, first=0):
            for path in future_paths:
                hits = np.nonzero(((path[:5] - robot_xy) ** 2).sum(axis=1) < r2)[0]
                if len(hits):
                    traj -= cfg.trajectory / (1.0 + hits[0])
        terms["trajectory"] = traj
    else:  # the paper's formula
        terms["proximity"] = -cfg.proximity * float(np.exp(-near).sum())
        traj = 0.0
        for path in future_paths if _any_corner_within(future_paths, robot_xy, r2, first=1) else ():
            future = path[1:]  # k = t+1 .. t+H
            close = ((future - robot_xy) ** 2).sum(axis=1) < r2
            traj -= cfg.trajectory * float((close / (np.arange(len(future)) + 2.0)).sum())
        terms["trajectory"] = traj
    return float(sum(terms.values())), terms


def _any_corner_within(future_paths: list[np.ndarray], robot_xy: np.ndarray, r2: float, first: int) -> bool:
    """Whether any human's path corner ``first``..4 lies within ``sqrt(r2)`` of the robot.

    One vectorised test over all humans; the per-human scan above runs only when it passes
    (rarely: the radius is 0.05 m), which keeps the reward cheap on every other step.
    """
    corners = [p[first:5] for p in future_paths]
    if not corners:
        return False
    return bool((((np.concatenate(corners) - robot_xy) ** 2).sum(axis=1) < r2).any())
