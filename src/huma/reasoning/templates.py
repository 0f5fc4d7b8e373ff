"""Template answers for the five SNEI task categories, written from privileged state.

The teacher backend and ``huma vlm make-data`` describe what the privileged planner sees and
why it acts: **perception** (who is where), **prediction** (where they go next), **reasoning**
(the social rule that applies), **action** (the plan tokens) and **explanation** (why this
plan). Wording is drawn from a seeded generator so that the SFT text is varied but
reproducible. ``full_answer`` joins the five parts in the reasoning-mode format that
``plan.parse_plan`` and ``reasoner.extract_explanation`` read back.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np

from huma.actions import Action
from huma.reasoning.plan import DEFAULT_PLAN_LENGTH, format_plan
from huma.reasoning.prompt import FULL_ANSWER_PARTS, Task

PERSONAL_SPACE_M = 1.0  # the PSC radius the hybrid's switch uses
PREDICTION_HORIZON_S = 2.0


@dataclass(frozen=True)
class HumanView:
    """One person in the robot frame (x forward, y left), metres and m/s."""

    x: float
    y: float
    vx: float
    vy: float

    @property
    def distance(self) -> float:
        return math.hypot(self.x, self.y)


@dataclass(frozen=True)
class Situation:
    goal_distance_m: float
    goal_angle_rad: float
    humans: tuple[HumanView, ...]
    plan: tuple[Action, ...]


def _direction(x: float, y: float) -> str:
    bearing = math.degrees(math.atan2(y, x))
    if abs(bearing) <= 20:
        return "straight ahead"
    if abs(bearing) >= 135:
        return "behind"
    side = "left" if bearing > 0 else "right"
    return f"ahead on the {side}" if abs(bearing) < 60 else f"to the {side}"


def _motion(h: HumanView) -> str:
    speed = math.hypot(h.vx, h.vy)
    if speed < 0.1:
        return "is standing still"
    closing = -(h.x * h.vx + h.y * h.vy) / max(h.distance, 1e-6)
    if closing > 0.5 * speed:
        return "is walking toward the robot"
    if closing < -0.5 * speed:
        return "is walking away"
    return "is crossing from right to left" if h.vy > 0 else "is crossing from left to right"


def _pick(rng: np.random.Generator, options: list[str]) -> str:
    return options[int(rng.integers(len(options)))]


def perception(s: Situation, rng: np.random.Generator) -> str:
    goal = f"The goal is {s.goal_distance_m:.1f} m away, {_direction(math.cos(s.goal_angle_rad), math.sin(s.goal_angle_rad))}."
    if not s.humans:
        return _pick(rng, ["No person is in view.", "I see no people nearby."]) + " " + goal
    near = min(s.humans, key=lambda h: h.distance)
    count = len(s.humans)
    people = "one person" if count == 1 else f"{count} people"
    first = _pick(rng, [f"I see {people}.", f"There {'is' if count == 1 else 'are'} {people} around the robot."])
    closest = _pick(rng, [
        f"The closest person is {near.distance:.1f} m away, {_direction(near.x, near.y)}.",
        f"The nearest one stands {_direction(near.x, near.y)} at {near.distance:.1f} m.",
    ])  # fmt: skip
    return f"{first} {closest} {goal}"


def prediction(s: Situation, rng: np.random.Generator) -> str:
    if not s.humans:
        return "Nobody is expected to come close in the next seconds."
    near = min(s.humans, key=lambda h: h.distance)
    fx, fy = near.x + PREDICTION_HORIZON_S * near.vx, near.y + PREDICTION_HORIZON_S * near.vy
    future = math.hypot(fx, fy)
    trend = "closer to" if future < near.distance - 0.2 else "farther from" if future > near.distance + 0.2 else "at about the same distance from"
    return _pick(rng, [
        f"The closest person {_motion(near)}; in {PREDICTION_HORIZON_S:.0f} s they will be {trend} the robot, about {future:.1f} m away.",
        f"The nearest person {_motion(near)} and should be about {future:.1f} m away in {PREDICTION_HORIZON_S:.0f} s.",
    ])  # fmt: skip


def _intent(plan: tuple[Action, ...]) -> Action:
    """The action that characterises a plan: its first non-FORWARD action, else FORWARD."""
    first = plan[0] if plan else Action.STOP
    if first is not Action.FORWARD:
        return first
    counts = Counter(a for a in plan if a is not Action.FORWARD)
    return counts.most_common(1)[0][0] if counts else Action.FORWARD


_REASONS = {
    Action.PAUSE: ["A person is about to cross my path, so waiting is safer than moving.",
                   "Moving now would bring me within 1 m of a person; I should let them pass first."],
    Action.BACKWARD: ["A person is too close in front of me, so I should back off to restore personal space.",
                      "I am inside someone's personal space; stepping back gives them room."],
    Action.LEFT: ["The way to the goal bends left, and the left side keeps a safe distance from people.",
                  "Turning left avoids the person and points me toward free space."],
    Action.RIGHT: ["The way to the goal bends right, and the right side keeps a safe distance from people.",
                   "Turning right avoids the person and points me toward free space."],
    Action.FORWARD: ["The path ahead is clear of people, so I can keep moving toward the goal.",
                     "Nobody blocks the way forward; progress toward the goal is safe."],
    Action.STOP: ["I have reached the goal, so I should stop.", "The goal is within reach; the episode can end."],
}
_EXPLANATIONS = {
    Action.PAUSE: "I wait so that the person can pass at a comfortable distance before I continue.",
    Action.BACKWARD: "I step back to keep at least 1 m from the person, then resume toward the goal.",
    Action.LEFT: "I turn left to follow a path that keeps clear of people and leads to the goal.",
    Action.RIGHT: "I turn right to follow a path that keeps clear of people and leads to the goal.",
    Action.FORWARD: "I move forward because the way to the goal is free and nobody is too close.",
    Action.STOP: "I stop because I have arrived at the goal.",
}


def reasoning(s: Situation, rng: np.random.Generator) -> str:
    return _pick(rng, _REASONS[_intent(s.plan)])


def explanation(s: Situation, rng: np.random.Generator) -> str:
    return _EXPLANATIONS[_intent(s.plan)]


def full_answer(s: Situation, rng: np.random.Generator) -> str:
    parts = (perception(s, rng), prediction(s, rng), reasoning(s, rng), format_plan(s.plan), explanation(s, rng))
    return "\n".join(f"{name}: {text}" for name, text in zip(FULL_ANSWER_PARTS, parts))


def answers(s: Situation, rng: np.random.Generator) -> dict[Task, str]:
    """One answer per task category, for one situation."""
    return {
        Task.PERCEPTION: perception(s, rng),
        Task.PREDICTION: prediction(s, rng),
        Task.REASONING: reasoning(s, rng),
        Task.ACTION: format_plan(s.plan),
        Task.EXPLANATION: explanation(s, rng),
        Task.FULL: full_answer(s, rng),
    }


def random_situation(rng: np.random.Generator, n_actions: int = DEFAULT_PLAN_LENGTH) -> Situation:
    humans = tuple(
        HumanView(float(rng.uniform(-1, 5)), float(rng.uniform(-3, 3)), float(rng.normal(0, 0.6)), float(rng.normal(0, 0.6)))
        for _ in range(int(rng.integers(0, 4)))
    )
    plan = tuple(Action(int(a)) for a in rng.integers(0, len(Action), n_actions))
    return Situation(float(rng.uniform(0.1, 12)), float(rng.uniform(-math.pi, math.pi)), humans, plan)


def full_answer_examples(seed: int = 0, count: int = 200) -> list[str]:
    """Random five-part answers (tokenizer training text)."""
    rng = np.random.default_rng(seed)
    return [full_answer(random_situation(rng), rng) for _ in range(count)]
