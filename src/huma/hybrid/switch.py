"""When the hybrid asks the reasoner: HUMA's PSC_W switch and a plain distance trigger.

HUMA (section 3, "conditional reasoning") keeps a rolling window of the last W binary
compliance signals

    c_t = 1[d_t > r]          d_t: Euclidean distance to the closest human, r = 1.0 m
    PSC_W(t) = (1 / |w_t|) · Σ_{s ∈ w_t} c_s,     w_t = the last min(t, W) steps

and lets the RL policy act while PSC_W ≥ θ; the reasoner is asked for a plan when PSC_W < θ.
This differs from Falcon's PSC metric (``huma.sim.metrics``): Euclidean (not geodesic) distance, strict
``>``, and a window instead of the whole episode.

Choices the paper leaves open (documented in docs/hybrid.md):

* **W = 5** (1.25 s at the 0.25 s control period). With θ = 0.8 and ``<`` the switch fires on
  the second non-compliant step among the last five, so one glancing reading does not wake the
  VLM, but an approaching person (who closes the last 0.45 m to contact in about two steps)
  does. Early in the episode the window holds the steps seen so far, so a person already
  inside r at the start fires the switch at once.
* The comparison is a setting: ``lt`` (the paper's PSC_W < θ) or ``le`` (PSC_W ≤ θ; the
  paper's figure shows the VLM firing at "PSC = 0.800" with θ = 0.8).

Both triggers are small pure classes: ``update(distance) -> bool`` (True = ask the reasoner)
and ``reset()``; they hold no reference to the world.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from huma.errors import HumaError

COMPARISONS = ("lt", "le")


@dataclass(frozen=True)
class SwitchConfig:
    """PSC_W switch settings (defaults: the paper's θ and r; W is huma's choice)."""

    theta: float = 0.8
    """θ: the reasoner is asked when PSC_W falls below it."""
    window: int = 5
    """W: the compliance signals PSC_W averages."""
    radius: float = 1.0
    """r (m): a step complies when the closest human is farther."""
    comparison: str = "lt"
    """``lt`` (PSC_W < θ, the paper's) or ``le`` (PSC_W ≤ θ)."""

    def __post_init__(self) -> None:
        if not 0.0 < self.theta <= 1.0:
            raise HumaError(f"theta must be in (0, 1] (a PSC_W fraction), got {self.theta}")
        if not (isinstance(self.window, int) and self.window >= 1):
            raise HumaError(f"window W must be an integer >= 1, got {self.window!r}")
        if self.comparison not in COMPARISONS:
            raise HumaError(f"comparison must be one of {', '.join(COMPARISONS)}, got {self.comparison!r}")
        if self.comparison == "le" and self.theta >= 1.0:
            raise HumaError("theta = 1.0 with comparison 'le' fires on every step; use theta < 1 or 'lt'")
        if self.radius <= 0:
            raise HumaError(f"switch radius must be > 0 m, got {self.radius}")


class PscWindowSwitch:
    """HUMA's PSC_W switch over a rolling window of compliance signals."""

    def __init__(self, config: SwitchConfig = SwitchConfig()):
        self.config = config
        self.signals: deque[int] = deque(maxlen=config.window)

    def reset(self) -> None:
        self.signals.clear()

    @property
    def psc_w(self) -> float:
        """PSC_W over the window so far (1.0 before the first step)."""
        return sum(self.signals) / len(self.signals) if self.signals else 1.0

    def update(self, distance: float) -> bool:
        """Record c_t = 1[d_t > r]; True when PSC_W < θ (``lt``) or ≤ θ (``le``)."""
        self.signals.append(int(distance > self.config.radius))
        value, theta = self.psc_w, self.config.theta
        return value < theta if self.config.comparison == "lt" else value <= theta


class DistanceTrigger:
    """The ablation's plain trigger: ask the reasoner whenever the closest human is nearer than r."""

    def __init__(self, radius: float = 1.0):
        if radius <= 0:
            raise HumaError(f"distance trigger radius must be > 0 m, got {radius}")
        self.radius = radius
        self.last_distance = float("inf")

    def reset(self) -> None:
        self.last_distance = float("inf")

    @property
    def psc_w(self) -> float:
        """1.0 or 0.0: the instantaneous compliance, so logs and videos read like PSC_W's."""
        return float(self.last_distance > self.radius)

    def update(self, distance: float) -> bool:
        self.last_distance = distance
        return distance < self.radius


class EveryStepTrigger:
    """The ``vlm`` policy's trigger: the reasoner is asked whenever no plan is queued."""

    psc_w = float("nan")

    def reset(self) -> None:
        return None

    def update(self, distance: float) -> bool:
        return True
