"""The hybrid's settings, each defined once: ``HumaConfig`` and the keys ``--policy huma``/``vlm`` take.

``HumaConfig`` is the validated configuration the controller runs with (its parts:
``SwitchConfig``, ``QueueConfig``, ``TimingMode``, ``LatencyModel``). Settings travel as
string-keyed dicts (the ``huma eval`` flags, ``PolicySpec`` kwargs, ``huma ros run
--policy-arg``, the benchmark's ablations); ``HybridSettings`` is their one definition: one
field per key, with its default (taken from the config it sets) and what it means. The key
lists (``HUMA_KEYS``, ``VLM_KEYS``, ``HUMA_ONLY_KEYS``) are read from its fields.

A key given as None takes its default, except where the field says ``none_is_off``: there None
switches the rule off.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

from huma.errors import HumaError
from huma.hybrid.plan_queue import QueueConfig
from huma.hybrid.reasoners import make_reasoner
from huma.hybrid.switch import DistanceTrigger, PscWindowSwitch, SwitchConfig
from huma.hybrid.thinking import ThinkingConfig
from huma.hybrid.timing import LatencyModel, TimingMode
from huma.policies.stuck import StuckConfig
from huma.reasoning.plan import DEFAULT_PLAN_LENGTH
from huma.reasoning.reasoner import Reasoner

TRIGGERS = ("psc_w", "distance")


@dataclass(frozen=True)
class HumaConfig:
    """Every rule of the hybrid (defaults: the paper's θ = 0.8, r = 1.0 m, n = 8, freeze)."""

    switch: SwitchConfig = field(default_factory=SwitchConfig)
    """The PSC_W switch (θ, W, r)."""
    trigger: str = "psc_w"
    """What asks the reasoner when a person is near: ``psc_w`` (the paper's switch) or ``distance``."""
    trigger_radius: float = 1.0
    """The distance trigger's r (m)."""
    plan_length: int = DEFAULT_PLAN_LENGTH
    """Actions per plan n; also the steps the reasoner rests after a fallback."""
    queue: QueueConfig = field(default_factory=QueueConfig)
    """When a running plan is dropped."""
    timing: TimingMode = TimingMode.FREEZE
    """How the world moves while the reasoner thinks."""
    latency: LatencyModel = field(default_factory=LatencyModel)
    """How long the reasoner thinks, for ``pause``, ``realistic`` and ``async``."""
    thinking: ThinkingConfig = field(default_factory=ThinkingConfig)
    """The ``async`` mode's forecast, arrival check and think-time margin."""
    timeout_s: float | None = None
    """A slower answer is a fallback (None: no timeout)."""
    stuck_turns: int | None = StuckConfig.turns
    """Stuck trigger: turns in place in a row (None: off)."""
    stuck_steps: int | None = StuckConfig.steps
    """Stuck trigger: steps without getting closer to the goal (None: off)."""

    def __post_init__(self) -> None:
        if self.trigger not in TRIGGERS:
            raise HumaError(f"trigger must be one of {', '.join(TRIGGERS)}, got {self.trigger!r}")
        if self.plan_length < 1:
            raise HumaError(f"--plan-length must be >= 1, got {self.plan_length}")
        if self.timeout_s is not None and self.timeout_s <= 0:
            raise HumaError(f"timeout must be > 0 s, got {self.timeout_s}")
        if self.stuck_turns is not None and self.stuck_turns < 1:
            raise HumaError(f"--stuck-turns must be >= 1 (or off), got {self.stuck_turns}")
        if self.stuck_steps is not None and self.stuck_steps < 1:
            raise HumaError(f"--stuck-steps must be >= 1 (or off), got {self.stuck_steps}")

    def make_trigger(self):
        if self.trigger == "distance":
            return DistanceTrigger(self.trigger_radius)
        return PscWindowSwitch(self.switch)


def setting(default, *, flag: str | None = None, vlm: bool = False, none_is_off: bool = False):
    """A ``HybridSettings`` field: ``flag`` is the ``huma eval`` flag that sets it, ``vlm`` marks a
    setting of ``--policy vlm`` too, and with ``none_is_off`` a None switches its rule off."""
    return field(default=default, metadata={"flag": flag, "vlm": vlm, "none_is_off": none_is_off})


@dataclass(frozen=True)
class HybridSettings:
    """The keyword settings of ``--policy huma`` (all fields) and ``--policy vlm`` (those marked ``vlm``).

    The field order is the order the error messages list the keys in.
    """

    checkpoint: str | None = setting(None, flag="--checkpoint")
    """RL checkpoint of the fast policy (None: the shipped weights)."""
    reasoner: str = setting("shipped", flag="--reasoner", vlm=True)
    """Reasoner backend: teacher, transformers, openai or shipped."""
    model: str | None = setting(None, flag="--model", vlm=True)
    """The reasoner's model directory or served model name."""
    adapter: str | None = setting(None, flag="--adapter", vlm=True)
    """PEFT LoRA adapter directory of the reasoner."""
    base_url: str | None = setting(None, flag="--base-url", vlm=True)
    """OpenAI-compatible server URL."""
    timing: str = setting(HumaConfig.timing.value, flag="--timing", vlm=True)
    """How the world moves while the reasoner thinks: freeze, pause, realistic or async."""
    latency: str = setting("default", flag="--latency", vlm=True)
    """How long the reasoner thinks: measured, served, fixed:SECONDS, lognormal:MEDIAN:SIGMA or default (per backend)."""
    lead: float = setting(ThinkingConfig.lead_s, flag="--lead")
    """async: seconds beyond the expected latency the forecast trigger looks ahead."""
    anticipate: bool = setting(ThinkingConfig.anticipate)
    """async: the request describes the expected arrival step (False: the request-time observation)."""
    arrival_check: bool = setting(ThinkingConfig.arrival_check)
    """async: check a plan against the current observation when it arrives."""
    rollout_check: bool = setting(ThinkingConfig.rollout_check)
    """async: at every step, drop a running plan that would drive into a predicted person."""
    think_clearance: float = setting(ThinkingConfig.think_clearance, flag="--think-clearance")
    """async: while thinking, a FORWARD this close (m) to a predicted person runs as PAUSE (0: off)."""
    clock: str = setting("steps")
    """async: ``steps`` delivers answers after simulated control steps (evaluation, lockstep);
    ``wall`` runs each call in a worker thread on the wall clock (a robot: ``huma ros run``)."""
    theta: float = setting(SwitchConfig.theta, flag="--theta")
    """PSC_W switch threshold θ."""
    window: int = setting(SwitchConfig.window, flag="--window")
    """PSC_W window W."""
    plan_length: int = setting(HumaConfig.plan_length, flag="--plan-length", vlm=True)
    """Actions per plan n."""
    modality: str | None = setting(None, flag="--modality", vlm=True)
    """The reasoner's fused-image input setting (None: the reasoner's default)."""
    deterministic: bool | None = setting(None, flag="--sample")
    """The RL fast policy takes its argmax; ``--sample`` sets False (None: the RL policy's default)."""
    fast_policy: str = setting("rl")
    """The policy that drives while the reasoner is not consulted."""
    trigger: str = setting(HumaConfig.trigger)
    """What asks the reasoner when a person is near: psc_w or distance."""
    trigger_radius: float = setting(HumaConfig.trigger_radius)
    """The distance trigger's r (m)."""
    radius: float = setting(SwitchConfig.radius)
    """The PSC_W compliance radius r (m)."""
    comparison: str = setting(SwitchConfig.comparison)
    """PSC_W < θ (lt, the paper's) or PSC_W ≤ θ (le)."""
    recover_steps: int | None = setting(QueueConfig.recover_steps, none_is_off=True)
    """Switch-off steps that drop a running plan (None: never)."""
    unsafe_clearance: float = setting(QueueConfig.unsafe_clearance)
    """Free depth ahead (m) below which a planned FORWARD drops the plan (0: no check)."""
    timeout: float | None = setting(HumaConfig.timeout_s, vlm=True)
    """A slower reasoner answer (s) is a fallback (None: no timeout)."""
    stuck_turns: int | str | None = setting(HumaConfig.stuck_turns, flag="--stuck-turns", none_is_off=True)
    """Stuck trigger: turns in place in a row (0, off or None: off)."""
    stuck_steps: int | str | None = setting(HumaConfig.stuck_steps, flag="--stuck-steps", none_is_off=True)
    """Stuck trigger: steps without getting closer to the goal (0, off or None: off)."""
    reasoner_deadline: float | None = setting(None, flag="--reasoner-deadline", vlm=True)
    """Wall-clock limit of one served (openai) call, retries included (None: the backend's 30 s)."""
    prompt_card: str | None = setting(None, flag="--prompt-card", vlm=True)
    """The served (openai) model's prompt card, a directory or its huma_prompt.json (None: ``model``'s, when it
    is the directory the server loaded)."""

    def switch_config(self) -> SwitchConfig:
        return SwitchConfig(theta=float(self.theta), window=int(self.window), radius=float(self.radius),
                            comparison=self.comparison)

    def latency_model(self) -> LatencyModel:
        return LatencyModel.parse(self.latency, self.reasoner)

    def huma_config(self) -> HumaConfig:
        """The hybrid's validated configuration (a bad value is a one-line ``HumaError``)."""
        switch = self.switch_config()
        queue = QueueConfig(recover_steps=self.recover_steps, unsafe_clearance=float(self.unsafe_clearance))
        return HumaConfig(
            switch=switch,
            trigger=self.trigger,
            trigger_radius=float(self.trigger_radius),
            plan_length=int(self.plan_length),
            queue=queue,
            timing=TimingMode.parse(self.timing),
            latency=self.latency_model(),
            thinking=ThinkingConfig(lead_s=float(self.lead), anticipate=_flag("anticipate", self.anticipate),
                                    arrival_check=_flag("arrival_check", self.arrival_check),
                                    rollout_check=_flag("rollout_check", self.rollout_check),
                                    think_clearance=float(self.think_clearance)),
            timeout_s=self.timeout,
            stuck_turns=_count_or_off("--stuck-turns", self.stuck_turns),
            stuck_steps=_count_or_off("--stuck-steps", self.stuck_steps),
        )

    def build_reasoner(self, policy: str) -> Reasoner:
        """The reasoner these settings name; ``policy`` picks the shipped one."""
        return make_reasoner(self.reasoner, self.model, self.adapter, self.base_url, int(self.plan_length),
                             self.modality, policy=policy, deadline_s=self.reasoner_deadline,
                             prompt_card=self.prompt_card)


FIELDS = {f.name: f for f in fields(HybridSettings)}
HUMA_KEYS = tuple(FIELDS)
VLM_KEYS = tuple(name for name, f in FIELDS.items() if f.metadata["vlm"])
# set by a ``huma eval`` flag but hybrid-only: ``--policy vlm`` says to drop them
HUMA_ONLY_KEYS = tuple(name for name, f in FIELDS.items() if f.metadata["flag"] and not f.metadata["vlm"])


def _count_or_off(flag: str, value) -> int | None:
    """A stuck-trigger count, or 0 / "off" / None to switch that condition off (the paper's rule)."""
    if value is None or str(value).lower() in ("0", "off", "none"):
        return None
    try:
        return int(value)
    except ValueError:
        raise HumaError(f"{flag}: expected a count or 'off', got {value!r}") from None


CLOCKS = ("steps", "wall")


def _flag(name: str, value) -> bool:
    """A boolean setting given as a bool or as true/false text (``--policy-arg anticipate=false``)."""
    if isinstance(value, bool):
        return value
    text = str(value).lower()
    if text in ("1", "true", "yes", "on"):
        return True
    if text in ("0", "false", "no", "off"):
        return False
    raise HumaError(f"{name}: expected true or false, got {value!r}")


def _given(kw: dict, keys) -> HybridSettings:
    """``HybridSettings`` from the ``keys`` of ``kw``; None is the default unless it means off."""
    return HybridSettings(**{k: v for k, v in kw.items()
                             if k in keys and (v is not None or FIELDS[k].metadata["none_is_off"])})


def huma_settings(kw: dict) -> HybridSettings:
    """The settings of ``--policy huma``; an unknown key is a one-line ``HumaError``."""
    unknown = sorted(set(kw) - set(HUMA_KEYS))
    if unknown:
        raise HumaError(f"--policy huma: unknown setting(s) {', '.join(unknown)}; expected {', '.join(HUMA_KEYS)}")
    return _given(kw, HUMA_KEYS)


def vlm_settings(kw: dict) -> HybridSettings:
    """The settings of ``--policy vlm``; a hybrid-only or unknown key is a one-line ``HumaError``."""
    misplaced = sorted(k for k in kw if k in HUMA_ONLY_KEYS and kw[k] is not None)
    if misplaced:
        raise HumaError(f"--policy vlm has no RL policy or switch; drop {', '.join(misplaced)} (huma only)")
    unknown = sorted(set(kw) - set(VLM_KEYS) - set(HUMA_ONLY_KEYS))
    if unknown:
        raise HumaError(f"--policy vlm: unknown setting(s) {', '.join(unknown)}; expected {', '.join(VLM_KEYS)}")
    return _given(kw, VLM_KEYS)
