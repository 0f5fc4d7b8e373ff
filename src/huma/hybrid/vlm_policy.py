"""The ``vlm`` policy: the reasoner alone, replanning every n steps (``huma eval --policy vlm``).

It is the hybrid with the switch always on: whenever no plan is queued it asks the reasoner for
n actions and executes them (the STOP and unsafe rules of the plan queue still apply; there is
no recovery drop). When the reasoner fails, the robot holds still (PAUSE) for n steps before
asking again, since there is no RL policy to fall back on.
"""

from __future__ import annotations

from huma.actions import Action
from huma.errors import HumaError
from huma.hybrid.controller import HumaConfig, HumaPolicy
from huma.hybrid.plan_queue import QueueConfig
from huma.hybrid.reasoners import make_reasoner
from huma.hybrid.switch import EveryStepTrigger
from huma.hybrid.timing import LatencyModel, TimingMode
from huma.policies.base import PolicyBase


class HoldPolicy(PolicyBase):
    """The ``vlm`` policy's stand-in for a fast policy: hold still (PAUSE) when there is no plan."""

    name = "hold"

    def reset(self, env_info: dict) -> None:
        return None

    def act(self, obs: dict, info: dict) -> Action:
        return Action.PAUSE


VLM_KEYS = ("reasoner", "model", "adapter", "base_url", "timing", "latency", "plan_length", "modality", "timeout")
HUMA_ONLY_KEYS = ("checkpoint", "theta", "window", "deterministic", "stuck_turns", "stuck_steps")


def make_vlm_policy(**kw):
    """``huma eval --policy vlm``: the reasoner alone (``freeze`` or ``pause`` timing)."""
    misplaced = sorted(k for k in kw if k in HUMA_ONLY_KEYS and kw[k] is not None)
    if misplaced:
        raise HumaError(f"--policy vlm has no RL policy or switch; drop {', '.join(misplaced)} (huma only)")
    unknown = sorted(set(kw) - set(VLM_KEYS) - set(HUMA_ONLY_KEYS))
    if unknown:
        raise HumaError(f"--policy vlm: unknown setting(s) {', '.join(unknown)}; expected {', '.join(VLM_KEYS)}")
    timing = TimingMode.parse(kw.get("timing") or "freeze")
    if timing is TimingMode.REALISTIC:
        raise HumaError("--policy vlm: --timing realistic needs a fast policy to drive meanwhile; use freeze or pause")
    name = kw.get("reasoner") or "shipped"
    plan_length = int(kw["plan_length"]) if kw.get("plan_length") is not None else HumaConfig.plan_length
    config = HumaConfig(
        plan_length=plan_length,
        queue=QueueConfig(recover_steps=None),
        timing=timing,
        latency=LatencyModel.parse(kw.get("latency") or "default", name),
        timeout_s=kw.get("timeout"),
        stuck_turns=None,  # the reasoner is asked every n steps anyway
        stuck_steps=None,
    )
    reasoner = make_reasoner(name, kw.get("model"), kw.get("adapter"), kw.get("base_url"), plan_length,
                             kw.get("modality"))
    return HumaPolicy(HoldPolicy(), reasoner, config, trigger=EveryStepTrigger(), name="vlm")
