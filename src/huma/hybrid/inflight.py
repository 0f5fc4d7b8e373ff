"""Reasoner calls in flight, for ``async`` timing: asked at one step, answered at a later one.

A ``Request`` is stamped with its id, the episode it belongs to and the step it was asked at.
Two carriers deliver the ``Answer``:

* ``SteppedCalls`` — the simulator's clock: the reasoner answers at once, and the answer is
  delivered ceil(L / dt) control steps later, L from the latency model (a failed call is
  delivered at once and costs no simulated time), so runs are deterministic;
* ``ThreadedCalls`` — the wall clock of a robot: each call runs in a worker thread and is
  delivered when it returns, and not before the latency model's L has passed since it was
  asked (so ``fixed:2.4`` makes an instant reasoner answer in 2.4 s of real time). The decision
  loop never waits for it.

The hybrid decides what an answer is worth (``huma.hybrid.thinking``): an answer for another
episode, for a request it no longer waits for, or a second answer to one request is counted and
ignored.
"""

from __future__ import annotations

import queue
import threading
import time
from dataclasses import dataclass

import numpy as np

from huma.hybrid.timing import LatencyModel, latency_steps
from huma.reasoning.reasoner import Reasoner, ReasonerResult


@dataclass(frozen=True)
class Request:
    id: int
    episode: int
    step: int
    """The control step it was asked at."""
    wall_s: float
    """``time.monotonic()`` when it was asked."""
    expected_steps: int
    """The steps after which the request expects its answer (what it was anticipated for)."""
    recovers: bool
    """True when a person asked for it (the plan's recovery drop applies); False for the stuck trigger."""


@dataclass(frozen=True)
class Answer:
    request: Request
    result: ReasonerResult | None
    error: str | None = None
    latency_s: float = 0.0
    """The latency the answer took (simulated or real), seconds."""


class Calls:
    """What both carriers share: the reasoner, the latency model and its episode-seeded generator,
    and the measured call durations (for the ``measured`` model's expected latency)."""

    def __init__(self, reasoner: Reasoner, latency: LatencyModel, dt: float):
        self.reasoner = reasoner
        self.latency = latency
        self.dt = dt
        self.measured: list[float] = []
        self.rng = np.random.default_rng(0)

    def reset(self, dt: float, seed: int) -> None:
        self.dt = dt
        self.rng = np.random.default_rng(seed)


class SteppedCalls(Calls):
    """Answers delivered after the latency model's steps on the simulator's clock."""

    def __init__(self, reasoner: Reasoner, latency: LatencyModel, dt: float):
        super().__init__(reasoner, latency, dt)
        self._due: list[tuple[int, Answer]] = []

    def reset(self, dt: float, seed: int) -> None:
        super().reset(dt, seed)
        self._due.clear()

    def submit(self, request: Request, obs: dict, info: dict) -> None:
        try:
            result = self.reasoner.reason(obs, info)
        except Exception as exc:  # any reasoner failure is an answer with an error, never fatal
            self._due.append((request.step, Answer(request, None, f"{type(exc).__name__}: {exc}")))
            return
        self.measured.append(result.latency_s)
        seconds = self.latency.seconds(result.latency_s, self.rng)
        self._due.append((request.step + latency_steps(seconds, self.dt), Answer(request, result, latency_s=seconds)))

    def ready(self, step: int) -> list[Answer]:
        """The answers due by ``step``, in the order they were asked."""
        out = [a for due, a in self._due if due <= step]
        self._due = [(due, a) for due, a in self._due if due > step]
        return out

    def age_s(self, request: Request, step: int) -> float:
        return (step - request.step) * self.dt


class ThreadedCalls(Calls):
    """Answers delivered from worker threads on the wall clock (the ROS node, a served model)."""

    def __init__(self, reasoner: Reasoner, latency: LatencyModel, dt: float):
        super().__init__(reasoner, latency, dt)
        self._answers: queue.Queue[Answer] = queue.Queue()
        self._lock = threading.Lock()  # one reasoner call at a time: models are not thread-safe

    def submit(self, request: Request, obs: dict, info: dict) -> None:
        floor_s = self.latency.seconds(0.0, self.rng)  # fixed or drawn; 0 for measured
        threading.Thread(target=self._call, args=(request, obs, info, floor_s), name=f"huma-reason-{request.id}",
                         daemon=True).start()

    def _call(self, request: Request, obs: dict, info: dict, floor_s: float) -> None:
        try:
            with self._lock:
                result = self.reasoner.reason(obs, info)
            self.measured.append(result.latency_s)
            answer = Answer(request, result, latency_s=max(result.latency_s, floor_s))
        except Exception as exc:  # any reasoner failure is an answer with an error, never fatal
            answer = Answer(request, None, f"{type(exc).__name__}: {exc}")
        wait = request.wall_s + (answer.latency_s if answer.error is None else 0.0) - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        self._answers.put(answer)

    def ready(self, step: int) -> list[Answer]:
        out = []
        while True:
            try:
                out.append(self._answers.get_nowait())
            except queue.Empty:
                return out

    def age_s(self, request: Request, step: int) -> float:
        return time.monotonic() - request.wall_s
