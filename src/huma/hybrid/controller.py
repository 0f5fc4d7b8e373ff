"""HUMA, the hybrid: a fast RL policy drives; the reasoner is consulted when a person comes close.

Every step (paper section 3):

1. the switch reads d_t, the closest-human distance, and updates PSC_W (``huma.hybrid.switch``);
2. the fast policy acts on the observation, always, so its LSTM keeps consuming the stream and
   the hand-back is smooth (the action it would have taken is discarded while a plan runs, and
   the executed RL-space action is fed back as its previous action);
3. when PSC_W < θ and no plan is queued or pending, the reasoner is asked for an n-action plan;
   so it is, beyond the paper, when the robot is **stuck**: it has turned in place
   ``stuck_turns`` times in a row (36 × 10° = a full circle), or the point-goal distance has
   not come 5 cm below its minimum so far for ``stuck_steps`` steps (40 = 10 s). The RL
   policy times out on a quarter of the val episodes, turning on the spot or circling a room
   (docs/rl-experiments.md), and being stuck is a moment that matters as much as a close
   person. Such a plan is not dropped by the recovery rule (no person is involved), and the
   stuck counters start again from zero;
4. the plan is executed from the queue (``huma.hybrid.plan_queue``: recovery / unsafe /
   exhausted drops, the STOP rule); otherwise the fast policy's action is executed.

How the world moves while the reasoner thinks is the timing mode (``huma.hybrid.timing``):
``freeze`` applies the plan at once; ``pause`` emits PAUSE for ceil(L/dt) steps, then the plan;
``realistic`` keeps the fast policy's actions for ceil(L/dt) steps, then applies the plan that
was computed from the request-time observation. ``async`` (huma's deployable mode,
``huma.hybrid.thinking``) asks early on a forecast, anticipates the arrival step, checks the plan
when it lands and keeps driving meanwhile. All go through the ordinary episode loop
(``huma.sim.env.run_episode``), so the environment needs no hook.

Fallbacks: a reasoner exception, an answer slower than ``timeout_s`` (measured wall-clock) or an
unparseable answer leaves the fast policy in control; the event is counted (``vlm_fallbacks``)
and the reasoner is not asked again for n steps. A truncated plan runs its parsed actions and
then hands back, as the paper's deployment fills a short plan from the RL policy.
"""

from __future__ import annotations

import math
import time

import numpy as np

from huma.actions import Action
from huma.errors import HumaError
from huma.hybrid.plan_queue import PlanQueue
from huma.hybrid.inflight import Answer
from huma.hybrid.settings import CLOCKS, HumaConfig, huma_settings
from huma.hybrid.thinking import AsyncThinking, episode_seed
from huma.hybrid.timing import TimingMode, latency_steps
from huma.policies.base import PolicyBase, as_policy, make_policy, policy_entry
from huma.policies.stuck import StuckConfig, StuckDetector
from huma.reasoning.plan import PlanStatus
from huma.reasoning.reasoner import ImagePromptReasoner
from huma.sim.config import StepConfig


class HumaPolicy(PolicyBase):
    """The hybrid controller (``--policy huma``); also the ``vlm`` policy with an always-on trigger."""

    def __init__(self, fast, reasoner, config: HumaConfig = HumaConfig(), trigger=None, name: str = "huma",
                 threaded: bool = False):
        """``threaded``: in ``async`` timing, run each reasoner call in a worker thread on the wall
        clock (the ROS node) instead of delivering it after simulated steps."""
        self.name = name
        self.fast = as_policy(fast)
        self.reasoner = reasoner
        self.config = config
        self.trigger = trigger if trigger is not None else config.make_trigger()
        self.queue = PlanQueue(config.queue)
        self.stuck = StuckDetector(StuckConfig(turns=config.stuck_turns, steps=config.stuck_steps))
        self.dt = StepConfig.dt  # the world's control period, read again at each reset
        self.thinking = None
        if config.timing is TimingMode.ASYNC:
            self.thinking = AsyncThinking(reasoner, config.thinking, config.latency, config.switch.radius,
                                          threaded=threaded)
        self._reset_episode()

    # ------------------------------------------------------------------ episode state
    def _reset_episode(self) -> None:
        self.trigger.reset()
        self.queue.clear()
        self.pending: tuple[Action, ...] | None = None
        self.pending_recovers = True  # False for a plan the stuck trigger asked for
        self.plan_source = "vlm"  # who asked for the queued plan: the switch (vlm) or the stuck trigger (stuck)
        self.stuck.reset()
        self.wait = 0
        self.cooldown = 0
        self.steps = 0
        self.vlm_steps = 0
        self.wait_steps = 0
        self.calls = 0
        self.stuck_calls = 0
        self.fallbacks = 0
        self.truncated = 0
        self.call_seconds: list[float] = []
        self.errors: list[str] = []
        self.control = "rl"
        self.last_action: Action | None = None
        self.last_request_obs: dict | None = None

    @property
    def needs_rgb(self) -> bool:
        """True when the reasoner reads the RGB camera (the world must run with ``rgb=True``)."""
        return isinstance(self.reasoner, ImagePromptReasoner) and self.reasoner.config.fuse.modality.needs_rgb

    @property
    def needs_route(self) -> bool:
        """True when the fast policy follows a route."""
        return self.fast.needs_route

    def reset(self, env_info: dict) -> None:
        world_config = env_info.get("config")
        if world_config is not None:
            self.dt = world_config.step.dt
            self.queue.max_depth = world_config.camera.max_depth
            if self.needs_rgb and not world_config.rgb:
                raise HumaError(f"--modality {self.reasoner.config.fuse.modality.value} needs RGB observations; "
                                "run the world with rgb=True")
        self.fast.reset(env_info)
        self._reset_episode()
        if self.thinking is not None:
            self.thinking.reset(world_config.step if world_config is not None else None, episode_seed(env_info))

    # ------------------------------------------------------------------ reasoning
    def _request(self, obs: dict, info: dict) -> None:
        """Ask the reasoner; on success the plan becomes pending for ceil(L/dt) steps (0 in freeze)."""
        self.calls += 1
        # the reasoner's telemetry says what the robot did last (the teacher keeps it on near-ties)
        obs = {**obs, "last_action": -1 if self.last_action is None else int(self.last_action)}
        self.last_request_obs = obs
        try:
            result = self.reasoner.reason(obs, info)
        except Exception as exc:  # any reasoner failure is a counted fallback, never fatal
            self._fallback(f"{type(exc).__name__}: {exc}")
            return
        if not self._accept(result, result.latency_s):
            return
        self.pending = tuple(result.plan.actions)
        frozen = self.config.timing is TimingMode.FREEZE
        self.wait = 0 if frozen else latency_steps(self.config.latency.seconds(result.latency_s), self.dt)

    def _accept(self, result, latency_s: float) -> bool:
        """Count a reasoner answer; False (a counted fallback) when it is too slow or unparseable."""
        self.call_seconds.append(result.latency_s)
        if self.config.timeout_s is not None and latency_s > self.config.timeout_s:
            self._fallback(f"answer took {latency_s:.2f} s > timeout {self.config.timeout_s:g} s")
            return False
        if result.plan.status is PlanStatus.UNPARSEABLE:
            self._fallback(f"unparseable answer {result.raw_text[:60]!r}")
            return False
        self.truncated += int(result.plan.status is PlanStatus.TRUNCATED)
        return True

    def _fallback(self, message: str) -> None:
        self.fallbacks += 1
        if len(self.errors) < 3:
            self.errors.append(message)
        self.cooldown = self.config.plan_length

    # ------------------------------------------------------------------ acting
    def _emit(self, action: Action, control: str) -> Action:
        self.steps += 1
        self.control = control
        self.last_action = action
        self.queue.executed(action)
        self.stuck.executed(action)
        if control != "rl":
            self.vlm_steps += 1
            self.fast.observe_executed(action)
        return action

    def act(self, obs: dict, info: dict) -> Action:
        switch_on = self.trigger.update(float(np.asarray(obs["closest_human"]).reshape(-1)[0]))
        fast_action = self.fast.act(obs, info)
        self.stuck.observe(float(np.asarray(obs["pointgoal"]).reshape(-1)[0]))
        stuck = self.stuck.stuck
        if self.thinking is not None:
            return self._act_async(obs, info, switch_on, stuck, fast_action)
        if self.cooldown:
            self.cooldown -= 1
        elif (switch_on or stuck) and self.pending is None and not self.queue:
            if not switch_on:  # the stuck trigger: fresh counters, no recovery drop
                self.stuck_calls += 1
                self.stuck.restart()
                self.queue.turns_in_place = 0  # the spinning rule counts afresh too
            self._request(obs, info)
            self.pending_recovers = switch_on
        if self.pending is not None:
            if self.wait > 0:
                self.wait -= 1
                if self.config.timing is TimingMode.PAUSE:
                    self.wait_steps += 1
                    return self._emit(Action.PAUSE, "wait")
                return self._emit(fast_action, "rl")
            self.queue.load(self.pending, drop_on_recovery=self.pending_recovers)
            self.plan_source = "vlm" if self.pending_recovers else "stuck"
            self.pending = None
        planned = self.queue.next_action(obs, switch_on)
        if planned is not None:
            return self._emit(planned, self.plan_source)
        if self.queue.spun:  # the spinning rule dropped the plan: RL drives n steps before the next call
            self.queue.spun = False
            self.cooldown = self.config.plan_length
        return self._emit(fast_action, "rl")

    # ------------------------------------------------------------------ async timing
    def _act_async(self, obs: dict, info: dict, switch_on: bool, stuck: bool, fast_action: Action) -> Action:
        """One step of ``async`` timing (``huma.hybrid.thinking``): answers land, requests go out
        early, the plan runs, or the fast policy drives with the think-time margin."""
        t = self.thinking
        queued = tuple(self.queue.actions)
        people = t.observe(obs, info, queued)
        needed = switch_on or t.forecast_fires
        message = t.expire(self.steps)
        if message is not None:
            self._fallback(message)
        for answer in t.collect(self.steps):
            self._arrived(answer, people)
        if self.cooldown:
            self.cooldown -= 1
        elif (needed or stuck) and t.due(len(self.queue)):
            if not needed:  # the stuck trigger: fresh counters, no recovery drop
                self.stuck_calls += 1
                self.stuck.restart()
                self.queue.turns_in_place = 0
            self.calls += 1
            request_obs = {**obs, "last_action": -1 if self.last_action is None else int(self.last_action)}
            self.last_request_obs = request_obs
            t.ask(request_obs, info, self.steps, tuple(self.queue.actions), recovers=needed,
                  early=needed and not switch_on, wall_s=time.monotonic())
            for answer in t.collect(self.steps):  # an answer with no latency lands at once
                self._arrived(answer, people)
        guard = dict(obs=obs, max_depth=self.queue.max_depth, unsafe_clearance=self.queue.config.unsafe_clearance)
        if self.queue and t.plan_runs_into(tuple(self.queue.actions), people):
            self.queue.clear()  # stale advice that drives into someone: the fast policy and the guard take over
        planned = self.queue.next_action(obs, needed)
        if planned is not None:
            return self._emit(t.guard(planned, people, **guard), self.plan_source)
        if self.queue.spun:
            self.queue.spun = False
            self.cooldown = self.config.plan_length
        goal_distance = float(np.asarray(obs["pointgoal"]).reshape(-1)[0])
        action = t.guard(t.keep_moving(fast_action, people, goal_distance, self.queue.config.stop_radius), people,
                         **guard)
        if action != fast_action:  # the fast policy's LSTM embeds what was executed
            self.fast.observe_executed(action)
        return self._emit(action, "rl")

    def _arrived(self, answer: Answer, people: np.ndarray) -> None:
        t = self.thinking
        if answer.error is not None:
            t.degraded = True
            self._fallback(answer.error)
            return
        if not self._accept(answer.result, answer.latency_s):
            return
        t.degraded = False
        actions = t.arrive(answer, self.steps, people)
        if actions:
            self.queue.load(actions, drop_on_recovery=answer.request.recovers)
            self.plan_source = "vlm" if answer.request.recovers else "stuck"

    # ------------------------------------------------------------------ reporting
    def episode_stats(self) -> dict:
        """Per-episode counters merged into each ``episodes.jsonl`` row by ``run_episode``."""
        stats = {
            "vlm_calls": self.calls,
            "vlm_stuck_calls": self.stuck_calls,
            "vlm_step_share": self.vlm_steps / self.steps if self.steps else 0.0,
            "vlm_ms_per_call": 1000.0 * float(np.mean(self.call_seconds)) if self.call_seconds else None,
            "vlm_fallbacks": self.fallbacks,
            "vlm_steps": self.vlm_steps,
            "vlm_wait_steps": self.wait_steps,
            "vlm_truncated": self.truncated,
            "plan_drops": dict(self.queue.drops),
            "plan_stops_replaced": self.queue.stops_replaced,
        }
        if self.thinking is not None:
            stats.update(self.thinking.stats())
        if self.errors:
            stats["vlm_errors"] = list(self.errors)
        return stats

    def status(self) -> dict:
        """Who is in control (rl; vlm, or stuck for a plan the stuck trigger asked for; wait), PSC_W (None when the trigger has none) and the plan left."""
        psc_w = self.trigger.psc_w
        status = {"mode": self.control.upper(), "psc_w": float(psc_w) if math.isfinite(psc_w) else None,
                  "plan": [a.name for a in self.queue.actions]}
        if self.thinking is not None:
            status.update(self.thinking.status(self.steps))
        return status

    def caption(self) -> str:
        """Who is in control, PSC_W and the plan left, for the demo video."""
        plan = " ".join(a.name[0] for a in self.queue.actions)
        return f"{self.name}  control {self.control.upper()}  PSC_W {self.trigger.psc_w:.2f}  plan [{plan}]"

    def overlay(self) -> np.ndarray:
        """The fused image of the last reasoner request (black before the first), for videos."""
        if self.last_request_obs is None:
            return np.zeros((64, 64, 3), np.uint8)
        from huma.reasoning.fuse import FuseConfig, fuse

        cfg = self.reasoner.config.fuse
        obs = self.last_request_obs
        if cfg.modality.needs_rgb and "rgb" not in obs:
            cfg = FuseConfig()
        return fuse(obs.get("depth"), obs["pointgoal"], obs.get("rgb"), cfg)


def make_huma_policy(**kw) -> HumaPolicy:
    """``--policy huma``: build the hybrid from keyword settings (``HybridSettings``, all validated first)."""
    settings = huma_settings(kw)
    config = settings.huma_config()
    fast = policy_entry(settings.fast_policy)
    if fast.reasoning:
        raise HumaError(f"fast_policy must be a plain policy (rl, astar, orca, teacher), got {fast.name!r}")
    given = {"checkpoint": settings.checkpoint, "deterministic": settings.deterministic}
    fast_kw = {k: v for k, v in given.items() if v is not None}
    if fast_kw and not fast.learned:
        raise HumaError(f"{', '.join(fast_kw)} apply to the rl fast policy only, not {fast.name!r}")
    if fast.learned:
        fast_kw["escape_stuck"] = False  # the hybrid's stuck trigger asks the reasoner instead
    if settings.clock not in CLOCKS:
        raise HumaError(f"clock must be one of {', '.join(CLOCKS)}, got {settings.clock!r}")
    reasoner = settings.build_reasoner("huma")
    return HumaPolicy(make_policy(fast.name, **fast_kw), reasoner, config, threaded=settings.clock == "wall")
