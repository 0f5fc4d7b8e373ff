"""How the world evolves while the reasoner thinks (``--timing``) and how long it thinks (``--latency``).

Timing modes (HUMA's "time mode during VLM inference" ablation; docs/hybrid.md):

* ``freeze`` — the simulator is paused during inference; the plan is applied at the step it
  was asked for. The paper's best and least realistic setting (its Table 1 row).
* ``pause`` — the robot holds still (PAUSE steps, which count for every metric) while the crowd
  moves for the latency; then the plan runs.
* ``realistic`` — the robot keeps following the RL policy during the latency; the plan, computed
  from the observation at request time, is applied when it arrives.
* ``async`` — huma's deployable mode, beyond the paper (``huma.hybrid.thinking``): the reasoner is
  asked early, when a forecast says a person will come within r before an answer could land; the
  request describes the moment the answer is expected; the fast policy keeps driving with a
  safety margin meanwhile; and the plan is checked against the current observation on arrival.

A latency of L seconds costs ``latency_steps(L, dt) = ceil(L / dt)`` control steps in ``pause``
and ``realistic`` (a plan cannot be used before it exists); 2.425 s at dt = 0.25 s is 10 steps.
Both modes are expressed as the actions the hybrid emits through the ordinary episode loop, so
the environment needs no hook: a ``pause`` wait is exactly ``World.hold`` step by step.

Latency models:

* ``measured`` — the reasoner's own wall-clock for this call;
* ``fixed:SECONDS`` — a constant, e.g. ``fixed:2.425`` (the paper's ms per call), so a fast local
  model or the teacher reproduces the ablation of a slow one;
* ``lognormal:MEDIAN:SIGMA`` — a draw per call from a log-normal distribution with that median
  (s) and log-space spread, from a generator seeded by the episode, so a run is reproducible and
  a sharded run equals a serial one; ``fit_lognormal`` fits it to measured calls;
* ``default`` — per backend (``DEFAULT_LATENCY``): ``measured`` for real models, the paper's
  2.425 s for the instantaneous teacher that stands in for the VLM.

* ``served`` — ``measured`` for ``--reasoner openai`` only: the real round trip to the server.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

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
    ASYNC = "async"

    @classmethod
    def parse(cls, text: str) -> "TimingMode":
        try:
            return cls(text)
        except ValueError:
            raise HumaError(f"--timing must be one of {', '.join(m.value for m in cls)}, got {text!r}") from None


LATENCY_FORMS = "measured, served, default, fixed:SECONDS or lognormal:MEDIAN:SIGMA"


@dataclass(frozen=True)
class LatencyModel:
    """How long a call takes: measured (both None), ``fixed_s``, or log-normal (``median_s``, ``sigma``)."""

    fixed_s: float | None = None
    median_s: float | None = None
    sigma: float = 0.0

    @classmethod
    def parse(cls, text: str, backend: str) -> "LatencyModel":
        """``measured``, ``served``, ``fixed:SECONDS``, ``lognormal:MEDIAN:SIGMA`` or ``default`` (resolved for ``backend``)."""
        if text == "default":
            text = DEFAULT_LATENCY.get(backend, "measured")
        if text == "served":
            if backend != "openai":
                raise HumaError(f"--latency served is the round trip to a served model; it needs --reasoner openai, "
                                f"not {backend}")
            return cls()
        if text == "measured":
            return cls()
        head, *values = text.split(":")
        numbers = [_non_negative(v) for v in values]
        if head == "fixed" and len(numbers) == 1 and numbers[0] is not None:
            return cls(fixed_s=numbers[0])
        if head == "lognormal" and len(numbers) == 2 and None not in numbers and numbers[0] > 0:
            return cls(median_s=numbers[0], sigma=numbers[1])
        raise HumaError(f"--latency must be {LATENCY_FORMS} (seconds >= 0, median > 0), got {text!r}")

    def seconds(self, measured_s: float, rng: np.random.Generator | None = None) -> float:
        """This call's latency: the measured wall-clock, the fixed value, or a log-normal draw from ``rng``."""
        if self.fixed_s is not None:
            return self.fixed_s
        if self.median_s is not None:
            if rng is None:
                raise HumaError("a lognormal latency needs the episode's generator")
            return float(self.median_s * math.exp(self.sigma * rng.standard_normal()))
        return measured_s

    def expected_s(self, measured: list[float]) -> float:
        """The latency to plan for: the fixed value, the log-normal median, or the median of the
        calls measured so far (0 before the first)."""
        if self.fixed_s is not None:
            return self.fixed_s
        if self.median_s is not None:
            return self.median_s
        return float(np.median(measured)) if measured else 0.0

    def describe(self) -> str:
        if self.fixed_s is not None:
            return f"fixed:{self.fixed_s:g}"
        if self.median_s is not None:
            return f"lognormal:{self.median_s:g}:{self.sigma:g}"
        return "measured"


def fit_lognormal(seconds) -> LatencyModel:
    """The log-normal latency model of measured call durations (maximum likelihood: the median is
    the geometric mean, sigma the standard deviation of the logs)."""
    logs = np.log(np.asarray([s for s in seconds if s > 0], dtype=np.float64))
    if logs.size < 2:
        raise HumaError(f"fitting a latency model needs at least 2 positive call durations, got {logs.size}")
    return LatencyModel(median_s=float(math.exp(logs.mean())), sigma=float(logs.std()))


def _non_negative(text: str) -> float | None:
    try:
        value = float(text)
    except ValueError:
        return None
    return value if value >= 0 and math.isfinite(value) else None


def latency_steps(seconds: float, dt: float) -> int:
    """Control steps that pass before a plan asked for now can be applied: ceil(L / dt)."""
    return max(0, math.ceil(seconds / dt - 1e-9))
