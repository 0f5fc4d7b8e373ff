"""Is the robot stuck? A detector that needs only the point-goal sensor and the executed actions.

Stuck means either of (each optional):

* it has turned in place ``turns`` times in a row (36 × 10° = a full circle), or
* the point-goal distance has not come ``progress_m`` below its smallest value so far for
  ``steps`` steps (40 = 10 s at dt = 0.25 s).

A recurrent policy taking its argmax can lock into a cycle, turning on the spot or circling a
room until the episode times out (docs/rl-experiments.md). The hybrid asks its reasoner then
(``huma.hybrid.controller``), and the RL policy can sample its way out (``RLPolicy(escape_stuck=...)``).
"""

from __future__ import annotations

from dataclasses import dataclass

from huma.actions import Action
from huma.errors import HumaError


@dataclass(frozen=True)
class StuckConfig:
    turns: int | None = 36  # turns in place in a row (None: not this condition)
    steps: int | None = 40  # steps without getting closer to the goal (None: not this condition)
    progress_m: float = 0.05

    def __post_init__(self) -> None:
        for name in ("turns", "steps"):
            value = getattr(self, name)
            if value is not None and value < 1:
                raise HumaError(f"stuck {name} must be >= 1 (or off), got {value}")

    @property
    def enabled(self) -> bool:
        return self.turns is not None or self.steps is not None


class StuckDetector:
    """Call ``observe`` with each step's goal distance before acting and ``executed`` after."""

    def __init__(self, config: StuckConfig = StuckConfig()):
        self.config = config
        self.reset()

    def reset(self) -> None:
        """A new episode."""
        self.closest = float("inf")
        self.restart()

    def restart(self) -> None:
        """Count afresh (after acting on a detection); the closest distance so far is kept."""
        self.since_progress = 0
        self.turns_in_place = 0

    def observe(self, goal_distance: float) -> None:
        if goal_distance < self.closest - self.config.progress_m:
            self.closest, self.since_progress = goal_distance, 0
        else:
            self.since_progress += 1

    def executed(self, action: Action) -> None:
        self.turns_in_place = self.turns_in_place + 1 if action in (Action.LEFT, Action.RIGHT) else 0

    @property
    def stuck(self) -> bool:
        c = self.config
        return (c.turns is not None and self.turns_in_place >= c.turns) or (
            c.steps is not None and self.since_progress >= c.steps)
