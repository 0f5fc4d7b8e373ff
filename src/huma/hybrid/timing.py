"""How the world evolves while the reasoner thinks (``--timing``) and how long it thinks (``--latency``).

Timing modes (HUMA's "time mode during VLM inference" ablation; docs/hybrid.md):

* ``freeze`` — the simulator is paused during inference; the plan is applied at the step it
  was asked for. The paper's best and least realistic setting (its Table 1 row).
* ``pause`` — the robot holds still (PAUSE steps, which count for every metric) while the crowd
  moves for the latency; then the plan runs.
* ``realistic`` — the robot keeps following the RL policy during the latency; the plan, computed
  from the observation at request time, is applied when it arrives.

A latency of L seconds costs ``latency_steps(L, dt) = ceil(L / dt)`` control steps in ``pause``
and ``realistic`` (a plan cannot be used before it exists); 2.425 s at dt = 0.25 s is 10 steps.
Both modes are expressed as the actions the hybrid emits through the ordinary episode loop, so
the environment needs no hook: a ``pause`` wait is exactly ``World.hold`` step by step.

Latency models:

* ``measured`` — the reasoner's own wall-clock for this call;
* ``fixed:SECONDS`` — a constant, e.g. ``fixed:2.425`` (the paper's ms per call), so a fast local
  model or the teacher reproduces the ablation of a slow one;
* ``default`` — per backend (``DEFAULT_LATENCY``): ``measured`` for real models, the paper's
  2.425 s for the instantaneous teacher that stands in for the VLM.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from huma.errors import HumaError

PAPER_LATENCY_S = 2.425
DEFAULT_LATENCY = {
    "teacher": f"fixed:{PAPER_LATENCY_S}",
    "transformers": "measured",
    "shipped": "measured",
    "openai": "measured",
}


class TimingMode(str, Enum):
    FREEZE = "freeze"
    PAUSE = "pause"
    REALISTIC = "realistic"

    @classmethod
    def parse(cls, text: str) -> "TimingMode":
        try:
            return cls(text)
        except ValueError:
            raise HumaError(f"--timing must be one of {', '.join(m.value for m in cls)}, got {text!r}") from None


@dataclass(frozen=True)
class LatencyModel:
    """``fixed_s`` None means measured."""

    fixed_s: float | None = None

    @classmethod
    def parse(cls, text: str, backend: str) -> "LatencyModel":
        """``measured``, ``fixed:SECONDS`` or ``default`` (resolved for ``backend``)."""
        if text == "default":
            text = DEFAULT_LATENCY.get(backend, "measured")
        if text == "measured":
            return cls(None)
        head, _, value = text.partition(":")
        if head == "fixed":
            try:
                seconds = float(value)
            except ValueError:
                seconds = -1.0
            if seconds >= 0 and math.isfinite(seconds):
                return cls(seconds)
        raise HumaError(f"--latency must be measured, default or fixed:SECONDS (>= 0), got {text!r}")

    def seconds(self, measured_s: float) -> float:
        return measured_s if self.fixed_s is None else self.fixed_s

    def describe(self) -> str:
        return "measured" if self.fixed_s is None else f"fixed:{self.fixed_s:g}"


def latency_steps(seconds: float, dt: float) -> int:
    """Control steps that pass before a plan asked for now can be applied: ceil(L / dt)."""
    return max(0, math.ceil(seconds / dt - 1e-9))
