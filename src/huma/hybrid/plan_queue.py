"""The hybrid's plan executor: a queue of reasoner actions, in the style of an action-chunk queue.

The reasoner answers with n actions (HUMA: n = 8). The hybrid executes them one per step from
this queue, and the queue is **dropped** (the RL policy takes over again) when, checked in this
order at every step:

1. **recovered** — the switch has stayed off (PSC_W ≥ θ again, i.e. compliance has recovered
   by the switch's own measure) for ``recover_steps`` consecutive steps since the plan
   started: the person has gone, so the faster, goal-directed RL policy drives again. Tying
   the rule to the switch (not to a separate distance test) means a dropped plan is never
   re-requested at the very next step;
2. **unsafe** — the next action is FORWARD but the depth camera shows less than
   ``unsafe_clearance`` metres free ahead (minimum z-depth over the central half of the
   columns, the band the robot's body sweeps in the next step): a plan computed from an older
   observation (``realistic`` timing) must not drive the robot into what is now in front of it;
3. **spinning** — the next action turns in place although the robot has already turned in
   place ``max_turns_in_place`` times in a row (36 × 10° = one full circle, counting every
   executed action, RL's included). A reasoner told its last action was a turn can answer with
   more turns, get asked again because the person is still near, and spin until the episode
   times out; the hybrid then lets the RL policy drive for n steps before it asks again;
4. **exhausted** — all n actions have run.

**STOP rule.** Falcon ends the episode at any STOP and counts success only within 0.2 m of the
goal, so a STOP the reasoner emits while the goal is farther than ``stop_radius`` (the point-goal
distance, which is all a non-privileged policy sees) is executed as PAUSE: the robot holds for
that step and the plan continues. Near the goal STOP is kept and ends the episode.
"""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass
from enum import Enum

import numpy as np

from huma.actions import Action
from huma.errors import HumaError
from huma.sim.render import DepthCamera


class DropReason(str, Enum):
    RECOVERED = "recovered"
    UNSAFE = "unsafe"
    SPINNING = "spinning"
    EXHAUSTED = "exhausted"


@dataclass(frozen=True)
class QueueConfig:
    recover_steps: int | None = 2
    """Switch-off steps in a row that drop the plan (None: never, the ``vlm`` policy)."""
    unsafe_clearance: float = 0.5
    """Free depth ahead (m) below which a planned FORWARD drops the plan (0: no check)."""
    stop_radius: float = 0.2
    """Goal distance (m) beyond which a planned STOP runs as PAUSE (Falcon's success distance)."""
    max_turns_in_place: int | None = 36
    """Turns in place in a row after which a planned turn drops the plan (None: never)."""

    def __post_init__(self) -> None:
        if self.max_turns_in_place is not None and self.max_turns_in_place < 1:
            raise HumaError(f"max_turns_in_place must be >= 1 or None, got {self.max_turns_in_place}")
        if self.recover_steps is not None and self.recover_steps < 1:
            raise HumaError(f"recover_steps must be >= 1 or None, got {self.recover_steps}")
        if self.unsafe_clearance < 0 or self.stop_radius < 0:
            raise HumaError("unsafe_clearance and stop_radius must be >= 0 m")


def forward_clearance(depth01: np.ndarray, max_depth: float) -> float:
    """Free distance ahead (m): the minimum z-depth over the central half of the image columns.

    The floor never comes nearer than the camera height (1.25 m) in the bottom row, so only
    obstacles and people register below that.
    """
    d = np.asarray(depth01)
    d = d[..., 0] if d.ndim == 3 else d
    w = d.shape[1]
    return float(d[:, w // 4 : w - w // 4].min()) * max_depth


class PlanQueue:
    """Holds the current plan; ``next_action`` applies the drop and STOP rules each step."""

    def __init__(self, config: QueueConfig = QueueConfig(), max_depth: float = DepthCamera.max_depth):
        self.config = config
        self.max_depth = max_depth
        self.actions: deque[Action] = deque()
        self.streak = 0
        self.drop_on_recovery = True
        self.turns_in_place = 0
        self.spun = False
        self.drops: Counter[str] = Counter()
        self.stops_replaced = 0

    def __len__(self) -> int:
        return len(self.actions)

    def load(self, actions, drop_on_recovery: bool = True) -> None:
        """Start a new plan (replacing any queued one); ``drop_on_recovery=False`` exempts it
        from the recovery rule (a plan the hybrid's stuck trigger asked for, no person near)."""
        self.actions = deque(Action(int(a)) for a in actions)
        self.streak = 0
        self.drop_on_recovery = drop_on_recovery

    def clear(self) -> None:
        """Forget the plan and the counters (a new episode)."""
        self.actions.clear()
        self.streak = 0
        self.turns_in_place = 0
        self.spun = False
        self.drops = Counter()
        self.stops_replaced = 0

    def executed(self, action: Action) -> None:
        """Count turns in place over every executed action (the spinning rule)."""
        self.turns_in_place = self.turns_in_place + 1 if action in (Action.LEFT, Action.RIGHT) else 0

    def _drop(self, reason: DropReason) -> None:
        self.actions.clear()
        self.drops[reason.value] += 1

    def next_action(self, obs: dict, switch_on: bool) -> Action | None:
        """The plan's action for this step, or None when there is no plan (or it was dropped).

        ``switch_on`` is this step's switch output (True = the trigger still asks for the reasoner).
        """
        if not self.actions:
            return None
        c = self.config
        self.streak = 0 if switch_on else self.streak + 1
        if c.recover_steps is not None and self.drop_on_recovery and self.streak >= c.recover_steps:
            self._drop(DropReason.RECOVERED)
            return None
        if (
            self.actions[0] == Action.FORWARD
            and c.unsafe_clearance > 0
            and forward_clearance(obs["depth"], self.max_depth) < c.unsafe_clearance
        ):
            self._drop(DropReason.UNSAFE)
            return None
        if (
            self.actions[0] in (Action.LEFT, Action.RIGHT)
            and c.max_turns_in_place is not None
            and self.turns_in_place >= c.max_turns_in_place
        ):
            self._drop(DropReason.SPINNING)
            self.spun = True
            return None
        action = self.actions.popleft()
        if not self.actions:
            self.drops[DropReason.EXHAUSTED.value] += 1
        if action == Action.STOP and float(obs["pointgoal"][0]) >= c.stop_radius:
            self.stops_replaced += 1
            return Action.PAUSE
        return action
