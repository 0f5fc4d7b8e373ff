"""``async`` timing: thinking without stopping the world (huma, beyond the paper; docs/hybrid.md).

On a robot the world moves while the reasoner thinks for L seconds. The paper's ``realistic``
mode runs a plan made from the request-time observation ceil(L / dt) steps late, when the
encounter has moved on. ``async`` changes six things:

1. **Ask early.** Besides the paper's PSC_W switch, a forecast (``huma.hybrid.forecast``) asks
   when a tracked person, at constant velocity, will come within the switch radius r of the
   robot's odometry track within the expected latency plus ``lead_s``. While a plan runs and is
   still needed, the next one is asked for as soon as the plan has no more actions left than
   the answer takes steps, so plans follow each other without a gap.
2. **Plan for the moment the plan arrives.** With ``anticipate`` the request describes the
   expected arrival step (``huma.hybrid.anticipate``): the robot advanced along the queued
   plan's actions and then its odometry track, the people along their velocities.
3. **Check stale advice on arrival** (``check_arrival``), in this order, each outcome counted:
   the actions meant for steps that have already passed (the answer came later than expected)
   are trimmed; a plan for a person who is no longer within ``relevance_m`` over the plan's
   horizon is dropped (the encounter is over); leading moves that would bring the robot within
   ``contact_m`` of a person (constant velocity, one step) are trimmed. What is left runs.
4. **Keep moving while thinking.** The fast policy drives meanwhile, except that a FORWARD that
   would bring the robot within ``think_clearance`` of a predicted person runs as PAUSE: slower
   near people, never waiting when nobody is in the way. (A robot that asked because it is stuck
   holds until the answer lands: it was getting nowhere, and its arrival pose is then known.)
5. **A contact guard** on every executed action, plan or fast policy: an action that brings the
   robot within ``contact_m`` of a constant-velocity person within two steps, while another
   first move keeps farther away, is replaced by that move (``guarded_action``). A plan made
   seconds ago cannot know where a person steps now; the guard can.
6. **A rollout check** on a running plan (``rollout_check``): at every step the rest of the plan
   is driven open-loop against constant-velocity people, and the plan is dropped when it would
   come within ``contact_m`` of one (``plan_runs_into``); the fast policy and the guard take over.
   A stale plan of pauses passes the arrival check (standing still is safe for a step or two)
   and then waits for a robot-blind walker to arrive.

Faults: an answer for another episode, for a request no longer awaited, or a second answer to
one request is counted (``answers_ignored``) and ignored; a request unanswered after
``expiry_s`` is given up as a fallback; a reasoner error is a fallback, the hybrid says
``degraded`` in its status until a call succeeds again, and the fast policy drives meanwhile.
"""

from __future__ import annotations

import math
import zlib
from collections import Counter
from dataclasses import dataclass
from enum import Enum

import numpy as np

from huma.actions import Action
from huma.errors import HumaError
from huma.hybrid.anticipate import anticipate
from huma.hybrid.forecast import Approach, OdometryMotion, closest_approach, people_array, people_at
from huma.hybrid.inflight import Answer, Request, SteppedCalls, ThreadedCalls
from huma.hybrid.plan_queue import forward_clearance
from huma.hybrid.timing import latency_steps
from huma.reasoning.reasoner import tracked_people
from huma.sim.config import StepConfig


@dataclass(frozen=True)
class ThinkingConfig:
    """The ``async`` mode's rules (each a ``--policy huma`` key; docs/hybrid.md)."""

    lead_s: float = 0.5
    """Seconds beyond the expected latency the forecast looks ahead."""
    anticipate: bool = True
    """The request describes the expected arrival step (False: the request-time observation)."""
    arrival_check: bool = True
    """Check a plan against the current observation when it arrives (False: run it as it is)."""
    rollout_check: bool = True
    """At every step, drop the rest of a running plan when driving it open-loop would come within
    ``contact_m`` of a constant-velocity person (False: only its next action is guarded)."""
    think_clearance: float = 0.8
    """While thinking, a FORWARD that comes within this distance (m) of a predicted person runs as PAUSE (0: off)."""
    relevance_m: float = 2.0
    """A plan for a person is dropped on arrival when nobody is predicted within this distance (m) over its horizon."""
    contact_m: float = 0.65
    """Near-contact distance (m): leading moves of an arrived plan that come this close to a person are
    trimmed, and the contact guard replaces an action that would (0: neither)."""
    expiry_s: float | None = None
    """An unanswered request is given up after this long (None: 3 × the expected latency + 5 s)."""

    def __post_init__(self) -> None:
        for name in ("lead_s", "think_clearance", "relevance_m", "contact_m"):
            value = getattr(self, name)
            if not (value >= 0 and math.isfinite(value)):
                raise HumaError(f"{name} must be a distance or time >= 0, got {value!r}")
        if self.expiry_s is not None and self.expiry_s <= 0:
            raise HumaError(f"expiry_s must be > 0 s or None, got {self.expiry_s}")


class ArrivalOutcome(str, Enum):
    EXECUTED = "executed"
    TRIMMED = "trimmed"
    DROPPED = "dropped"


def robot_track(actions, motion: OdometryMotion, steps: int, step: StepConfig) -> np.ndarray:
    """(steps + 1, 3) [x, y, yaw] in the robot frame: the known ``actions`` first, then the odometry's CTRV."""
    out = np.zeros((steps + 1, 3))
    known = list(actions)[:steps]
    for k, action in enumerate(known):
        forward, turn = step.motion(action)
        x, y, yaw = out[k]
        out[k + 1] = (x + forward * math.cos(yaw), y + forward * math.sin(yaw), yaw + turn)
    rest = motion.track(steps - len(known))
    if len(rest) > 1:
        x0, y0, yaw0 = out[len(known)]
        c, s = math.cos(yaw0), math.sin(yaw0)
        tail = rest[1:]
        out[len(known) + 1:, 0] = x0 + c * tail[:, 0] - s * tail[:, 1]
        out[len(known) + 1:, 1] = y0 + s * tail[:, 0] + c * tail[:, 1]
        out[len(known) + 1:, 2] = yaw0 + tail[:, 2]
    return out


def move_clearance(action: Action, people: np.ndarray, step: StepConfig, dt: float) -> float:
    """The nearest person distance after ``action`` and one step of constant-velocity people (inf: nobody)."""
    if len(people) == 0:
        return math.inf
    forward, _ = step.motion(action)
    after = people_at(people, dt) - np.array([forward, 0.0])
    return float(np.linalg.norm(after, axis=1).min())


GUARD_MOVES = (Action.FORWARD, Action.BACKWARD, Action.PAUSE, Action.LEFT, Action.RIGHT)


def sequence_clearance(first: Action, people: np.ndarray, step: StepConfig, dt: float) -> float:
    """The best two-step clearance starting with ``first``: min over both steps of the nearest
    constant-velocity person, maximised over the second move."""
    forward, turn = step.motion(first)
    p1 = np.array([forward, 0.0])
    d1 = np.linalg.norm(people_at(people, dt) - p1, axis=1).min()
    people2 = people_at(people, 2 * dt)
    best = -math.inf
    for second in GUARD_MOVES:
        f2, _ = step.motion(second)
        p2 = p1 + f2 * np.array([math.cos(turn), math.sin(turn)])
        best = max(best, np.linalg.norm(people2 - p2, axis=1).min())
    return float(min(d1, best))


def guarded_action(intended: Action, people: np.ndarray, step: StepConfig, dt: float, contact_m: float,
                   forward_free: bool) -> Action:
    """``intended`` unless it leads within ``contact_m`` of a predicted person in two steps while
    another first move keeps farther away (FORWARD only when the depth shows room ahead)."""
    if len(people) == 0:
        return intended
    own = sequence_clearance(intended, people, step, dt)
    if own >= contact_m:
        return intended
    best, choice = own, intended
    for move in GUARD_MOVES:
        if move == intended or (move == Action.FORWARD and not forward_free):
            continue
        clearance = sequence_clearance(move, people, step, dt)
        if clearance > best + 0.05:
            best, choice = clearance, move
    return choice


def check_arrival(actions: tuple[Action, ...], late_steps: int, people: np.ndarray, approach: Approach,
                  about_person: bool, config: ThinkingConfig, step: StepConfig, dt: float
                  ) -> tuple[ArrivalOutcome, str, tuple[Action, ...]]:
    """What to do with a plan that arrives now: (outcome, reason, the actions to run)."""
    kept = tuple(actions)[max(0, late_steps):]
    reason = "late" if late_steps > 0 and len(kept) < len(actions) else ""
    if not kept:
        return ArrivalOutcome.DROPPED, "late", ()
    if about_person and approach.distance > config.relevance_m:
        return ArrivalOutcome.DROPPED, "over", ()
    start = len(kept)
    for i, action in enumerate(kept):
        if action not in (Action.FORWARD, Action.BACKWARD) or move_clearance(action, people, step, dt) >= config.contact_m:
            start = i
            break
    if start == len(kept):
        return ArrivalOutcome.DROPPED, "unsafe", ()
    if start > 0:
        kept, reason = kept[start:], "unsafe"
    if len(kept) < len(actions):
        return ArrivalOutcome.TRIMMED, reason, kept
    return ArrivalOutcome.EXECUTED, "", kept


class AsyncThinking:
    """The ``async`` part of one hybrid: requests in flight, the forecast, arrivals, the think-time margin.

    ``threaded=True`` runs each call in a worker thread on the wall clock (the ROS node);
    otherwise answers land after simulated steps.
    """

    def __init__(self, reasoner, config: ThinkingConfig, latency, radius: float, threaded: bool = False):
        self.config = config
        self.latency = latency
        self.radius = radius
        self.step_config = StepConfig()
        self.dt = self.step_config.dt
        carrier = ThreadedCalls if threaded else SteppedCalls
        self.calls = carrier(reasoner, latency, self.dt)
        self.motion = OdometryMotion(self.dt)
        self.episode = 0
        self.next_id = 0
        self.reset(None, 0)

    def reset(self, step_config: StepConfig | None, episode_seed: int) -> None:
        if step_config is not None:
            self.step_config = step_config
            self.dt = step_config.dt
        self.episode += 1
        self.calls.reset(self.dt, episode_seed)
        self.motion.reset(self.dt)
        self.in_flight: Request | None = None
        self.answered: set[int] = set()
        self.arrivals: Counter[str] = Counter()
        self.ignored: Counter[str] = Counter()
        self.early_calls = 0
        self.think_holds = 0
        self.guard_overrides = 0
        self.rollout_drops = 0
        self.expired = 0
        self.degraded = False
        self.last_outcome: str | None = None
        self.approach = Approach(math.inf, 0, None)

    # ------------------------------------------------------------------ forecast
    def expected_steps(self) -> int:
        return latency_steps(self.latency.expected_s(self.calls.measured), self.dt)

    def observe(self, obs: dict, info: dict, queued: tuple[Action, ...]) -> np.ndarray:
        """Update the odometry and the forecast for this step; returns the tracked people (K, 4)."""
        if "robot_position" in info and "robot_yaw" in info:
            self.motion.observe(info["robot_position"], info["robot_yaw"])
        people = people_array(tracked_people(obs, info))
        horizon = latency_steps(self.latency.expected_s(self.calls.measured) + self.config.lead_s, self.dt)
        track = robot_track(queued, self.motion, max(horizon, len(queued)), self.step_config)
        self.approach = closest_approach(people, track[: horizon + 1], self.dt, self.radius)
        return people

    @property
    def forecast_fires(self) -> bool:
        """A person is predicted within r before an answer asked now could run."""
        return self.approach.intrusion_step is not None

    def due(self, queued: int) -> bool:
        """True when a plan may be asked for now: none in flight, and the queue runs out before an answer lands."""
        return self.in_flight is None and queued <= self.expected_steps()

    # ------------------------------------------------------------------ requests and answers
    def ask(self, obs: dict, info: dict, step: int, queued: tuple[Action, ...], recovers: bool, early: bool,
            wall_s: float) -> None:
        expected = self.expected_steps()
        request = Request(self.next_id, self.episode, step, wall_s, expected, recovers)
        self.next_id += 1
        self.in_flight = request
        self.early_calls += int(early)
        if self.config.anticipate and expected > 0:
            # a stuck robot holds while it waits (``keep_moving``), so its track is known: it stays put
            track = (robot_track(queued, self.motion, expected, self.step_config) if recovers
                     else np.zeros((expected + 1, 3)))
            obs, info = anticipate(obs, info, track, self.dt)
        self.calls.submit(request, obs, info)

    def expire(self, step: int) -> str | None:
        """Give up the request in flight once it is older than ``expiry_s``; returns the message."""
        if self.in_flight is None:
            return None
        limit = self.config.expiry_s
        if limit is None:
            limit = 3.0 * self.latency.expected_s(self.calls.measured) + 5.0
        age = self.calls.age_s(self.in_flight, step)
        if age <= limit:
            return None
        self.in_flight = None
        self.expired += 1
        return f"no answer after {age:.1f} s (limit {limit:.1f} s)"

    def collect(self, step: int) -> list[Answer]:
        """This step's answers to the request in flight; others are counted and ignored."""
        usable = []
        for answer in self.calls.ready(step):
            request = answer.request
            if request.episode != self.episode:
                self.ignored["old_episode"] += 1
            elif request.id in self.answered:
                self.ignored["duplicate"] += 1
            elif self.in_flight is None or request.id != self.in_flight.id:
                self.ignored["old_request"] += 1
            else:
                self.answered.add(request.id)
                self.in_flight = None
                usable.append(answer)
        return usable

    def arrive(self, answer: Answer, step: int, people: np.ndarray) -> tuple[Action, ...]:
        """The actions of an arrived plan that still apply (``check_arrival``), counted by outcome.

        The encounter test follows the plan's own track: the robot will drive it."""
        actions = tuple(answer.result.plan.actions)
        if not self.config.arrival_check:
            outcome, reason, kept = ArrivalOutcome.EXECUTED, "", actions
        else:
            late = (step - answer.request.step) - answer.request.expected_steps if self.config.anticipate else 0
            track = robot_track(actions, self.motion, len(actions), self.step_config)
            approach = closest_approach(people, track, self.dt, self.radius)
            outcome, reason, kept = check_arrival(actions, late, people, approach, answer.request.recovers,
                                                  self.config, self.step_config, self.dt)
        self.arrivals[f"{outcome.value}_{reason}" if reason else outcome.value] += 1
        self.last_outcome = outcome.value
        return kept

    def plan_runs_into(self, actions: tuple[Action, ...], people: np.ndarray) -> bool:
        """Whether the rest of a running plan, driven open-loop, would come within ``contact_m`` of a
        constant-velocity person (``rollout_check``); counted."""
        if not self.config.rollout_check or self.config.contact_m <= 0 or not actions or len(people) == 0:
            return False
        track = robot_track(actions, self.motion, len(actions), self.step_config)
        ahead = closest_approach(people, track, self.dt, self.config.contact_m)
        runs_into = ahead.intrusion_step is not None and ahead.intrusion_step > 0
        self.rollout_drops += int(runs_into)
        return runs_into

    def guard(self, action: Action, people: np.ndarray, obs: dict, max_depth: float,
              unsafe_clearance: float) -> Action:
        """The contact guard on every executed action (``guarded_action``), counted."""
        if self.config.contact_m <= 0 or action == Action.STOP:
            return action
        free = forward_clearance(obs["depth"], max_depth) >= unsafe_clearance if "depth" in obs else False
        guarded = guarded_action(action, people, self.step_config, self.dt, self.config.contact_m, free)
        self.guard_overrides += int(guarded != action)
        return guarded

    def keep_moving(self, action: Action, people: np.ndarray, goal_distance: float, stop_radius: float) -> Action:
        """The think-time margin: a FORWARD too close to a predicted person runs as PAUSE, and so
        does a STOP short of the goal (the plan's STOP rule: the answer is on its way). While the
        stuck trigger's request is in flight the robot holds: it was getting nowhere, and holding
        makes the moment the answer lands predictable."""
        if self.in_flight is not None and action == Action.STOP and goal_distance >= stop_radius:
            self.think_holds += 1
            return Action.PAUSE
        if self.in_flight is not None and not self.in_flight.recovers:
            self.think_holds += int(action != Action.PAUSE)
            return Action.PAUSE
        if (self.in_flight is not None and action == Action.FORWARD and self.config.think_clearance > 0
                and move_clearance(action, people, self.step_config, self.dt) < self.config.think_clearance):
            self.think_holds += 1
            return Action.PAUSE
        return action

    # ------------------------------------------------------------------ reporting
    def stats(self) -> dict:
        return {
            "vlm_early_calls": self.early_calls,
            "plan_arrivals": dict(self.arrivals),
            "answers_ignored": dict(self.ignored),
            "vlm_expired": self.expired,
            "think_holds": self.think_holds,
            "guard_overrides": self.guard_overrides,
            "plan_rollout_drops": self.rollout_drops,
        }

    def status(self, step: int) -> dict:
        request = self.in_flight
        return {"thinking": request is not None,
                "request_age_s": None if request is None else round(self.calls.age_s(request, step), 3),
                "last_arrival": self.last_outcome, "degraded": self.degraded}


def episode_seed(env_info: dict) -> int:
    """A seed for the episode's latency draws: the episode id's checksum (0 without an episode)."""
    episode = env_info.get("episode")
    return zlib.crc32(str(getattr(episode, "episode_id", "")).encode()) if episode is not None else 0
