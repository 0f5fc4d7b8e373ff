"""The one interface every reasoner backend implements, and the result it returns.

A reasoner turns one observation (the env's ``depth``, optional ``rgb``, ``pointgoal`` and
``closest_human``) into an n-action plan. ``ImagePromptReasoner`` holds the part shared by the
VLM backends: fuse the image (``fuse``), write the prompt (``prompt``), ask the backend for a
completion, time it and parse it (``plan``). Backends only implement ``complete(image, prompt,
task)``, which evaluation also calls directly on dataset images and prompts.

Modes: ``action`` (action-only: the answer is n tokens, generation stops there) and
``reasoning`` (the five-part answer Perception / Prediction / Reasoning / Action / Explanation;
the explanation is returned beside the plan).

The global-path waypoint of the telemetry (see ``prompt``) comes from ``obs["path_point"]``
([distance m, bearing rad], what a deployment with a map and a global planner supplies) or, in
the simulator, from the geodesic path of ``info["world"]`` (``astar.next_path_point``, the
path Falcon's ``oracle_shortest_path_sensor`` gives); with neither the prompt says no map.
"""

from __future__ import annotations

import abc
import re
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from huma.actions import last_action_from_obs

from huma.errors import HumaError
from huma.reasoning.fuse import FuseConfig, fuse
from huma.reasoning.plan import DEFAULT_PLAN_LENGTH, Plan, parse_plan
from huma.reasoning.prompt import Prompt, Task, Telemetry, TrackedPerson, build_prompt


class ReasonerError(HumaError, ValueError):
    """A reasoner could not be built or could not answer (missing model, server down, ...)."""


class ReasonerWarning(UserWarning):
    """A reasoner runs, but not as asked: no prompt card, a card over the caller's settings, an answer
    not in the format its model was trained to write (one line each)."""


class Mode(str, Enum):
    ACTION = "action"
    REASONING = "reasoning"

    @property
    def task(self) -> Task:
        return Task.ACTION if self is Mode.ACTION else Task.FULL


@dataclass(frozen=True)
class ReasonerConfig:
    """Settings shared by all backends."""

    mode: Mode = Mode.ACTION
    n_actions: int = DEFAULT_PLAN_LENGTH
    fuse: FuseConfig = field(default_factory=FuseConfig)
    path_line: bool = True  # False: no global-path waypoint and last action (the paper's telemetry)
    people_line: bool = False  # True: the tracked-people line; a model's prompt card decides


@dataclass(frozen=True)
class Completion:
    """What a backend's model returned for one prompt."""

    text: str
    prompt_tokens: int
    completion_tokens: int


@dataclass(frozen=True)
class ReasonerResult:
    plan: Plan
    raw_text: str
    latency_s: float
    prompt_tokens: int
    completion_tokens: int
    explanation: str | None
    backend: str


def path_point_from_world(state) -> tuple[float, float]:
    """Distance (m) and bearing (rad, + left) of the next geodesic-path waypoint, robot frame."""
    from huma.policies.astar import heading_error, next_path_point

    point = next_path_point(state)
    return float(np.hypot(*(point - state.robot_position))), float(heading_error(state, point))


def tracked_people(obs: Mapping[str, Any], info: Mapping[str, Any] | None = None) -> tuple[TrackedPerson, ...] | None:
    """People in the robot frame: ``obs["people"]`` or the tracker fields of ``info``; None if neither.

    ``obs["people"]`` is (K, 4) [x forward, y left, vx, vy] in the robot frame, for a deployment
    with its own tracker. Otherwise ``info["human_positions"]`` / ``info["human_velocities"]``
    (world frame) are rotated by ``info["robot_position"]`` / ``info["robot_yaw"]``: the
    simulator's info and the ROS node's (its people topic, velocities by finite differences)
    both carry them.
    """
    if "people" in obs:
        rows = np.asarray(obs["people"], dtype=np.float64)
        if rows.size and (rows.ndim != 2 or rows.shape[1] != 4):
            raise ReasonerError(f"observation['people']: expected (K, 4) [x, y, vx, vy] in the robot frame, got shape {rows.shape}")
        return tuple(TrackedPerson(*map(float, r)) for r in rows.reshape(-1, 4))
    keys = ("human_positions", "human_velocities", "robot_position", "robot_yaw")
    if info is None or any(k not in info for k in keys):
        return None
    c, s = np.cos(info["robot_yaw"]), np.sin(info["robot_yaw"])
    to_robot = np.array([[c, s], [-s, c]])
    positions = np.asarray(info["human_positions"], dtype=np.float64).reshape(-1, 2)
    velocities = np.asarray(info["human_velocities"], dtype=np.float64).reshape(-1, 2)
    rel = (positions - np.asarray(info["robot_position"], dtype=np.float64)) @ to_robot.T
    vel = velocities @ to_robot.T
    return tuple(TrackedPerson(float(p[0]), float(p[1]), float(v[0]), float(v[1])) for p, v in zip(rel, vel))


def telemetry_from_obs(obs: Mapping[str, Any], info: Mapping[str, Any] | None = None) -> Telemetry:
    """Read ``pointgoal`` [rho m, phi rad], ``closest_human`` (100 = none), the path waypoint and people.

    The waypoint is ``obs["path_point"]`` when given, else computed from ``info["world"]``;
    people come from ``tracked_people``.
    """
    if "pointgoal" not in obs:
        raise ReasonerError("observation: missing 'pointgoal' ([distance m, angle rad])")
    goal = np.asarray(obs["pointgoal"], dtype=np.float64).reshape(-1)
    if goal.size < 2:
        raise ReasonerError(f"observation['pointgoal']: expected 2 values, got {goal.size}")
    human = float(np.asarray(obs.get("closest_human", 100.0), dtype=np.float64).reshape(-1)[0])
    path: tuple[float | None, float | None] = (None, None)
    if "path_point" in obs:
        point = np.asarray(obs["path_point"], dtype=np.float64).reshape(-1)
        if point.size != 2:
            raise ReasonerError(f"observation['path_point']: expected [distance m, bearing rad], got {point.size} values")
        path = (float(point[0]), float(point[1]))
    elif info is not None and info.get("world") is not None:
        path = path_point_from_world(info["world"])
    return Telemetry(float(goal[0]), float(goal[1]), human, path_distance_m=path[0], path_angle_rad=path[1],
                     last_action=last_action_from_obs(obs), people=tracked_people(obs, info))


_EXPLANATION = re.compile(r"^[\s*#\-]*explanation\s*\**\s*:\s*(.*)", re.IGNORECASE | re.MULTILINE | re.DOTALL)


def extract_explanation(text: str) -> str | None:
    """The text after ``Explanation:`` in a reasoning-mode answer, or None."""
    match = _EXPLANATION.search(text)
    return match.group(1).strip() if match else None


class Reasoner(abc.ABC):
    """``reason(obs, info) -> ReasonerResult``; ``info`` is the env's info (privileged backends only)."""

    name: str = "reasoner"

    def __init__(self, config: ReasonerConfig = ReasonerConfig()):
        self.config = config

    @abc.abstractmethod
    def reason(self, obs: Mapping[str, Any], info: Mapping[str, Any] | None = None) -> ReasonerResult: ...

    def close(self) -> None:
        """Release held resources (model memory, connections); the default holds none."""


class ImagePromptReasoner(Reasoner):
    """fuse + prompt -> ``complete`` -> parse, timed end to end (image building included)."""

    def build_inputs(
        self, obs: Mapping[str, Any], info: Mapping[str, Any] | None = None
    ) -> tuple[np.ndarray, Prompt]:
        telemetry = telemetry_from_obs(obs, info)
        image = fuse(obs.get("depth"), obs["pointgoal"], obs.get("rgb"), self.config.fuse)
        c = self.config
        return image, build_prompt(telemetry, c.n_actions, c.mode.task, c.fuse, c.path_line, c.people_line)

    @abc.abstractmethod
    def complete(self, image: np.ndarray, prompt: Prompt, task: Task | None = None) -> Completion:
        """Answer one prompt; ``task`` (default: the mode's) decides the stop rule and token budget."""

    def reason(self, obs: Mapping[str, Any], info: Mapping[str, Any] | None = None) -> ReasonerResult:
        start = time.perf_counter()
        image, prompt = self.build_inputs(obs, info)
        completion = self.complete(image, prompt)
        plan = parse_plan(completion.text, self.config.n_actions)
        return ReasonerResult(
            plan=plan,
            raw_text=completion.text,
            latency_s=time.perf_counter() - start,
            prompt_tokens=completion.prompt_tokens,
            completion_tokens=completion.completion_tokens,
            explanation=extract_explanation(completion.text) if self.config.mode is Mode.REASONING else None,
            backend=self.name,
        )
