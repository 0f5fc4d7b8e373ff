"""The reasoner's text: static social-navigation rules plus per-step goal telemetry.

The rules go in the **system** message (the Qwen3-VL chat template adds none of its own); the
user message carries the fused image and the telemetry line the paper feeds the VLM: goal
distance (m), goal angle (rad, positive = left), closest human distance (m) and the number of
actions wanted. Beyond the paper, the telemetry can also carry the **next global-path waypoint**
(distance and bearing in the robot frame): a deployed stack has a map and a global planner
(nav2's global plan, ``huma ros --use-map``), and the teacher's first action follows that
geodesic path around walls, which neither the fused frame nor the Euclidean goal vector shows.
Without a map the line says so and the model steers by the goal bearing. Also beyond the
paper, the **people line** names the nearest tracked people (distance, bearing and how they
move): a single frame shows where a person is but not where they are going, and the teacher's
answer in a close encounter depends on that (``people_text``).
``build_prompt(path_line=False)`` writes the paper's telemetry alone; ``people_line=True`` adds
the people line (a model's prompt card, ``huma.reasoning.card``, says which lines it learnt).

``Task`` names the category-specific prompts of the five SNEI dimensions (perception,
prediction, reasoning, action, explanation) plus ``FULL``, the five-part answer that the
reasoner's *reasoning* mode produces. The *action-only* mode uses ``Task.ACTION``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from huma.actions import Action
from huma.reasoning.fuse import FuseConfig, legend

ACTION_VOCABULARY = " ".join(a.token for a in Action)

# The five parts of a reasoning-mode answer, in the SNEI order; ``plan`` reads the Action part.
FULL_ANSWER_PARTS = ("Perception", "Prediction", "Reasoning", "Action", "Explanation")

RULES = f"""Answer with action tokens from this vocabulary only: {ACTION_VOCABULARY}.
[FORWARD] moves one step ahead. [LEFT] and [RIGHT] turn in place. [BACKWARD] moves one step back.
[PAUSE] waits in place for one step: use it to wait for a person to pass.
[STOP] ends the episode: use it only when you have arrived at the goal, never to wait.
Social rules:
- Keep at least 1 m from every person; never cut through a group or in front of a walking person.
- When a person is on your path, yield: wait with [PAUSE], back off, or pass on the side away from them.
- Do not collide with obstacles; prefer open space.
- Make progress toward the goal whenever it is safe."""


class Task(str, Enum):
    """Which question the user message asks (category-specific prompts)."""

    PERCEPTION = "perception"
    PREDICTION = "prediction"
    REASONING = "reasoning"
    ACTION = "action"
    EXPLANATION = "explanation"
    FULL = "full"


_QUESTIONS = {
    Task.PERCEPTION: "Describe the people and obstacles you see: where they are and how far away.",
    Task.PREDICTION: "Predict where the nearby people will move in the next few seconds.",
    Task.REASONING: "Reason step by step about how to move toward the goal while respecting the social rules.",
    Task.ACTION: "Give the next {n} actions as exactly {n} tokens separated by spaces, and nothing else.",
    Task.EXPLANATION: "Explain in one or two sentences why the next actions are appropriate.",
    Task.FULL: (
        "Answer in five lines that start with 'Perception:', 'Prediction:', 'Reasoning:', 'Action:' and "
        "'Explanation:'. The Action line holds exactly {n} action tokens separated by spaces."
    ),
}


# Bearings within this of straight ahead read "ahead" in the text (the A* follower's 15° cone).
AHEAD_RAD = 0.26
# The people line lists at most this many tracked people, nearest first, within this range.
PEOPLE_LISTED = 2
PEOPLE_RANGE_M = 6.0
# Speeds (m/s) below this read "standing"; velocity components below it in magnitude are ignored.
MOTION_EPS_MPS = 0.15


def side_word(angle_rad: float) -> str:
    """A bearing in words: "ahead", "left" / "right", or "behind left" / "behind right" past 90°."""
    if abs(angle_rad) < AHEAD_RAD:
        return "ahead"
    side = "left" if angle_rad > 0 else "right"
    return f"behind {side}" if abs(angle_rad) > 1.5708 else side


@dataclass(frozen=True)
class TrackedPerson:
    """One person in the robot frame (x forward, y left): position (m) and velocity (m/s)."""

    x: float
    y: float
    vx: float
    vy: float

    @property
    def distance_m(self) -> float:
        return float(np.hypot(self.x, self.y))

    def motion(self) -> str:
        """"standing", or "approaching" / "moving away" / "passing", then "moving left" / "moving right".

        Approach is the velocity component along the line of sight; left/right is the sideways
        component in the robot frame, the direction the robot would have to dodge.
        """
        if np.hypot(self.vx, self.vy) < MOTION_EPS_MPS:
            return "standing"
        radial = (self.vx * self.x + self.vy * self.y) / max(self.distance_m, 1e-6)
        words = ["approaching" if radial < -MOTION_EPS_MPS else "moving away" if radial > MOTION_EPS_MPS else "passing"]
        if abs(self.vy) >= MOTION_EPS_MPS:
            words.append("moving left" if self.vy > 0 else "moving right")
        return ", ".join(words)

    def text(self) -> str:
        bearing = float(np.arctan2(self.y, self.x))
        return f"{self.distance_m:.2f} m at {bearing:+.2f} rad ({side_word(bearing)}), {self.motion()}"


def people_text(people: tuple[TrackedPerson, ...] | None) -> str:
    """The people line: the nearest ``PEOPLE_LISTED`` people within ``PEOPLE_RANGE_M``."""
    if people is None:
        return "People: not tracked."
    near = sorted((p for p in people if p.distance_m <= PEOPLE_RANGE_M), key=lambda p: p.distance_m)
    if not near:
        return f"People: none within {PEOPLE_RANGE_M:.0f} m."
    return "People: " + "; ".join(p.text() for p in near[:PEOPLE_LISTED]) + "."


@dataclass(frozen=True)
class Telemetry:
    """Per-step numbers the prompt reports (``pointgoal`` and ``closest_human`` of the env).

    ``path_distance_m`` / ``path_angle_rad``: the next global-path waypoint in the robot frame
    (None when no map or planner is known). ``last_action``: the action the robot executed last
    (None at the start of an episode, or when the caller does not say); beyond the paper, it
    tells the reasoner what it would be continuing (the teacher keeps it on near-ties).
    ``people``: tracked people in the robot frame (None when no tracker is known).
    """

    goal_distance_m: float
    goal_angle_rad: float
    closest_human_m: float
    path_distance_m: float | None = None
    path_angle_rad: float | None = None
    last_action: Action | None = None
    people: tuple[TrackedPerson, ...] | None = None

    def text(self, path_line: bool = True, people_line: bool = False) -> str:
        side = "left" if self.goal_angle_rad > 0 else "right" if self.goal_angle_rad < 0 else "straight ahead"
        human = (
            "none visible"
            if self.closest_human_m >= 99.0
            else f"{self.closest_human_m:.2f} m"
        )
        text = (
            f"Goal: {self.goal_distance_m:.2f} m away at {self.goal_angle_rad:+.2f} rad ({side}). "
            f"Closest human: {human}."
        )
        if path_line:
            if self.path_distance_m is None or self.path_angle_rad is None:
                text = f"{text} Path: no map, steer by the goal bearing."
            else:
                text = (
                    f"{text} Path: next waypoint {self.path_distance_m:.2f} m at {self.path_angle_rad:+.2f} rad "
                    f"({side_word(self.path_angle_rad)})."
                )
            last = "none" if self.last_action is None else f"[{Action(self.last_action).name}]"
            text = f"{text} Last action: {last}."
        return f"{text} {people_text(self.people)}" if people_line else text


@dataclass(frozen=True)
class Prompt:
    """A system text and a user text; the image goes before the user text."""

    system: str
    user: str


def build_prompt(
    telemetry: Telemetry,
    n_actions: int,
    task: Task = Task.ACTION,
    fuse_config: FuseConfig = FuseConfig(),
    path_line: bool = True,
    people_line: bool = False,
) -> Prompt:
    """System = robot role + image legend (matching the fused image) + ``RULES``; user = telemetry + question.

    ``path_line=False`` leaves out the global-path and last-action lines, ``people_line=True``
    adds the people line; ``path_line=False`` alone gives the paper's telemetry.
    """
    if n_actions < 1:
        raise ValueError(f"n_actions: expected >= 1, got {n_actions}")
    system = (
        "You control a wheeled robot that navigates to a goal among people.\n"
        f"The image is the robot's forward view. {legend(fuse_config)}\n{RULES}"
    )
    question = _QUESTIONS[Task(task)].format(n=n_actions)
    user = f"{telemetry.text(path_line, people_line)} Actions wanted: {n_actions}.\n{question}"
    return Prompt(system=system, user=user)
