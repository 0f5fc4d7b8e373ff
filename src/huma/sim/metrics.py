"""Falcon's episode metrics: SR, SPL, PSC and H-Coll, plus huma's extras.

Exactly as Falcon computes them (``falcon/additional_metric.py``):

* **SR** — success = STOP called while the geodesic distance to the goal is < 0.2 m.
* **SPL** — ``success · l / max(l, p)``: l the geodesic start-goal distance at reset, p the sum of
  per-step Euclidean displacements of the robot.
* **PSC** — the fraction of steps t ≥ 1 (the start pose is not counted) at which *every* active
  human is at distance ≥ 1.0 m; distance geodesic where a path exists, else Euclidean; 1.0 when
  the episode has no humans.
* **H-Coll** — 1 if the robot ever touched a human; such an episode ends and fails. Touch is
  approximated by centre distance < 0.25 + 0.3 m (Falcon uses physics contacts).

Extras: path length, the minimum and the mean per-step minimum human distance (both in PSC's
distance), steps, wall collisions, and the social-navigation fields of ``huma.sim.social`` when
the world hands its trajectory over.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from huma.sim import geodesic
from huma.sim.social import SocialTrace, social_metrics


def spl(success: bool, shortest: float, path_length: float) -> float:
    """Success weighted by path length (Anderson et al. 2018; Falcon's SPL measure)."""
    if not success or not np.isfinite(shortest):
        return 0.0
    return float(shortest / max(shortest, path_length, 1e-9))


def psc(compliant_steps: int, steps: int, human_num: int) -> float:
    """Personal-space compliance: compliant steps over steps (1.0 with no humans)."""
    if human_num == 0:
        return 1.0
    if steps == 0:
        return 1.0
    return compliant_steps / steps


def local_geodesic_patch(scene, a_xy: np.ndarray, reach: float) -> geodesic.GeodesicField:
    """The fast-marching field from ``a_xy`` over a square patch of free floor around it (the
    patch is its grid): everything :func:`local_geodesic` needs that does not depend on the people,
    so a caller whose robot has not moved (a turn, a STOP) can reuse it."""
    res = scene.resolution
    half = int(np.ceil((reach + 0.5) / res))
    i0, j0 = scene.world_to_cell(a_xy)
    rows, cols = scene.shape
    lo_i, hi_i = max(i0 - half, 0), min(i0 + half + 1, rows)
    lo_j, hi_j = max(j0 - half, 0), min(j0 + half + 1, cols)
    patch = scene.free[lo_i:hi_i, lo_j:hi_j]
    origin = (scene.origin[0] + lo_j * res, scene.origin[1] + lo_i * res)
    return geodesic.distance_field(patch, res, origin, np.asarray(a_xy, dtype=float))


def local_geodesic(scene, a_xy: np.ndarray, points: np.ndarray, reach: float,
                   patch: geodesic.GeodesicField | None = None) -> np.ndarray:
    """Geodesic distances from ``a_xy`` to ``points`` through free floor, within ``reach``.

    A fast-marching field on a square patch around ``a_xy`` only (the metric only needs to know
    whether a person is within ``reach``); points outside the patch or cut off by walls get
    ``max(euclidean, reach)``, and a robot cell outside the free floor falls back to Euclidean.
    ``patch`` is :func:`local_geodesic_patch`'s result for the same ``a_xy`` and ``reach``.
    """
    euclid = np.linalg.norm(points - a_xy, axis=1)
    field = local_geodesic_patch(scene, a_xy, reach) if patch is None else patch
    if not np.isfinite(field.values).any():
        return euclid
    out = np.empty(len(points))
    for k, p in enumerate(points):
        d = field.sample(p[0], p[1])
        out[k] = d if np.isfinite(d) else max(euclid[k], reach)
    return np.maximum(out, euclid)


@dataclass
class EpisodeMetrics:
    """Accumulates one episode's per-step quantities and reports Falcon's metrics at the end."""

    shortest: float
    human_num: int
    psc_radius: float = 1.0
    steps: int = 0
    compliant_steps: int = 0
    path_length: float = 0.0
    min_human_distance: float = float("inf")
    closest_distance_sum: float = 0.0
    steps_with_humans: int = 0
    wall_collisions: int = 0
    human_collision: bool = False
    success: bool = False
    stop_called: bool = False
    trace: SocialTrace | None = None
    """The executed trajectory (``World`` records it); ``None`` leaves the social fields out."""

    def record_step(self, displacement: float, human_distances: np.ndarray, wall_collision: bool) -> None:
        """One environment step (t ≥ 1) with the distances used for PSC."""
        self.steps += 1
        self.path_length += displacement
        self.wall_collisions += int(wall_collision)
        if len(human_distances):
            closest = float(human_distances.min())
            self.min_human_distance = min(self.min_human_distance, closest)
            self.closest_distance_sum += closest
            self.steps_with_humans += 1
            self.compliant_steps += int(bool((human_distances >= self.psc_radius).all()))
        else:
            self.compliant_steps += 1

    def summary(self) -> dict:
        """The episode's row: Falcon's metrics, the extras and (with a trace) the social fields.

        ``mean_min_human_distance`` is the mean over steps with people of the closest person's
        distance (Francis et al. 2023's average minimum distance to people), in PSC's distance
        like ``min_human_distance``; ``None`` without people.
        """
        row = {
            "success": bool(self.success),
            "spl": spl(self.success, self.shortest, self.path_length),
            "psc": psc(self.compliant_steps, self.steps, self.human_num),
            "human_collision": bool(self.human_collision),
            "steps": self.steps,
            "path_length": self.path_length,
            "min_human_distance": self.min_human_distance if np.isfinite(self.min_human_distance) else None,
            "mean_min_human_distance": (self.closest_distance_sum / self.steps_with_humans
                                        if self.steps_with_humans else None),
            "wall_collisions": self.wall_collisions,
            "stop_called": self.stop_called,
            "geodesic_start_distance": self.shortest,
            "human_num": self.human_num,
        }
        if self.trace is not None:
            row.update(social_metrics(self.trace, self.human_collision))
        return row


SUMMARY_KEYS = ("success", "spl", "psc", "human_collision")
ROBOSENSE_WEIGHTS = {"success": 0.4, "spl": 0.3, "psc": 0.3}
"""The RoboSense 2025 social-navigation track's score weights of SR, SPL and PSC."""


def robosense_score(sr: float, spl: float, psc: float) -> float:
    """The RoboSense 2025 social-navigation track's score, 0.4·SR + 0.3·SPL + 0.3·PSC (all in %).

    It ranks Social-HM3D entries; its Falcon baseline (SR 55.15, SPL 55.15, PSC 89.56) scores
    65.47. Linear in the per-episode metrics, so it is also the mean of per-episode scores."""
    w = ROBOSENSE_WEIGHTS
    return w["success"] * sr + w["spl"] * spl + w["psc"] * psc


def aggregate(rows: list[dict]) -> dict:
    """Mean SR, SPL, PSC and H-Coll (in %), like Falcon's ``result.json``, the episode count and
    the RoboSense score of those means (:func:`robosense_score`)."""
    if not rows:
        nan = float("nan")
        return {"episodes": 0, "SR": nan, "SPL": nan, "PSC": nan, "H-Coll": nan, "RoboSense": nan}
    def mean(k):
        return 100.0 * float(np.mean([float(r[k]) for r in rows]))
    out = {
        "episodes": len(rows),
        "SR": mean("success"),
        "SPL": mean("spl"),
        "PSC": mean("psc"),
        "H-Coll": mean("human_collision"),
    }
    out["RoboSense"] = robosense_score(out["SR"], out["SPL"], out["PSC"])
    return out


OUTCOMES = ("success", "human collision", "wrong stop", "step limit")


def outcome(row: dict) -> str:
    """How an episode ended: reached the goal, touched a person, called STOP away from the goal
    (which ends it unless ``stop_ends_episode`` is off), or none of these: the step limit."""
    if row["success"]:
        return "success"
    if row["human_collision"]:
        return "human collision"
    return "wrong stop" if row.get("stop_called") else "step limit"


def outcome_breakdown(rows: list[dict]) -> list[dict]:
    """Episodes, mean PSC (%) and mean steps per :func:`outcome`.

    PSC is a per-episode ratio, so the way episodes end shapes the mean: a policy that spends its
    step limit turning in an empty room scores near 100 there, while one that hesitates beside a
    person before being bumped scores low, whatever its route does in the episodes it finishes.
    """
    table = []
    for name in OUTCOMES:
        group = [r for r in rows if outcome(r) == name]
        if group:
            table.append({"outcome": name, "episodes": len(group),
                          "PSC": 100.0 * float(np.mean([r["psc"] for r in group])),
                          "steps": float(np.mean([r["steps"] for r in group]))})
    return table
