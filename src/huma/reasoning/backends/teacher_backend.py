"""The privileged planner as a reasoner, with template explanations of what it sees and why.

Wraps ``huma.policies.teacher.TeacherPolicy.plan(state, n, previous)``: it reads the true human
positions, velocities and paths from ``info["world"]`` (a ``WorldState``), so it bounds what a
perfect VLM could add, and it labels the SFT data of ``huma vlm make-data``. In reasoning mode
the answer is the five-part text of ``templates.full_answer``, built from the same privileged
state (humans in the robot frame, velocities relative to the robot), with wording drawn from a
generator seeded by the episode step so the same state always gets the same text.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from huma.actions import Action
from huma.reasoning.plan import Plan, PlanStatus, format_plan
from huma.reasoning.reasoner import (
    Mode,
    Reasoner,
    ReasonerConfig,
    ReasonerError,
    ReasonerResult,
    extract_explanation,
    telemetry_from_obs,
)
from huma.reasoning.templates import HumanView, Situation, full_answer


def situation_from_state(state, goal_distance_m: float, goal_angle_rad: float, plan: tuple[Action, ...]) -> Situation:
    """Humans of a ``WorldState`` in the robot frame (x forward, y left), relative velocities."""
    c, s = math.cos(state.robot_yaw), math.sin(state.robot_yaw)
    to_robot = np.array([[c, s], [-s, c]])  # R(-yaw)
    positions = np.asarray(state.human_positions, dtype=np.float64).reshape(-1, 2)
    velocities = np.asarray(state.human_velocities, dtype=np.float64).reshape(-1, 2)
    rel_pos = (positions - np.asarray(state.robot_position)) @ to_robot.T
    rel_vel = (velocities - np.asarray(state.robot_velocity)) @ to_robot.T
    humans = tuple(HumanView(float(p[0]), float(p[1]), float(v[0]), float(v[1])) for p, v in zip(rel_pos, rel_vel))
    return Situation(goal_distance_m, goal_angle_rad, humans, plan)


class TeacherReasoner(Reasoner):
    name = "teacher"

    def __init__(self, config: ReasonerConfig = ReasonerConfig(), planner=None):
        super().__init__(config)
        if planner is None:
            from huma.policies.teacher import TeacherPolicy

            planner = TeacherPolicy()
        self.planner = planner

    def reason(self, obs: Mapping[str, Any], info: Mapping[str, Any] | None = None) -> ReasonerResult:
        if not info or "world" not in info:
            raise ReasonerError("teacher reasoner: needs the privileged info['world'] (a WorldState)")
        start = time.perf_counter()
        state = info["world"]
        n = self.config.n_actions
        telemetry = telemetry_from_obs(obs)
        actions = tuple(self.planner.plan(state, n, previous=telemetry.last_action))
        text = format_plan(actions)
        if self.config.mode is Mode.REASONING:
            situation = situation_from_state(state, telemetry.goal_distance_m, telemetry.goal_angle_rad, actions)
            text = full_answer(situation, np.random.default_rng(int(getattr(state, "steps", 0))))
        return ReasonerResult(
            plan=Plan(actions, PlanStatus.COMPLETE if len(actions) >= n else PlanStatus.TRUNCATED, text, n),
            raw_text=text,
            latency_s=time.perf_counter() - start,
            prompt_tokens=0,
            completion_tokens=0,
            explanation=extract_explanation(text) if self.config.mode is Mode.REASONING else None,
            backend=self.name,
        )
