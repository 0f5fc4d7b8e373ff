"""The ``vlm`` policy: the reasoner alone, replanning every n steps (``huma eval --policy vlm``).

It is the hybrid with the switch always on: whenever no plan is queued it asks the reasoner for
n actions and executes them (the STOP and unsafe rules of the plan queue still apply; there is
no recovery drop). When the reasoner fails, the robot holds still (PAUSE) for n steps before
asking again, since there is no RL policy to fall back on.
"""

from __future__ import annotations

from huma.actions import Action
from huma.errors import HumaError
from huma.hybrid.controller import HumaPolicy
from huma.hybrid.plan_queue import QueueConfig
from huma.hybrid.settings import HumaConfig, vlm_settings
from huma.hybrid.switch import EveryStepTrigger
from huma.hybrid.timing import TimingMode
from huma.policies.base import PolicyBase


class HoldPolicy(PolicyBase):
    """The ``vlm`` policy's stand-in for a fast policy: hold still (PAUSE) when there is no plan."""

    name = "hold"

    def reset(self, env_info: dict) -> None:
        return None

    def act(self, obs: dict, info: dict) -> Action:
        return Action.PAUSE


def make_vlm_policy(**kw):
    """``huma eval --policy vlm``: the reasoner alone (``freeze`` or ``pause`` timing)."""
    settings = vlm_settings(kw)
    timing = TimingMode.parse(settings.timing)
    if timing in (TimingMode.REALISTIC, TimingMode.ASYNC):
        raise HumaError(f"--policy vlm: --timing {timing.value} needs a fast policy to drive meanwhile; "
                        "use freeze or pause")
    config = HumaConfig(
        plan_length=int(settings.plan_length),
        queue=QueueConfig(recover_steps=None),
        timing=timing,
        latency=settings.latency_model(),
        timeout_s=settings.timeout,
        stuck_turns=None,  # the reasoner is asked every n steps anyway
        stuck_steps=None,
    )
    return HumaPolicy(HoldPolicy(), settings.build_reasoner("vlm"), config, trigger=EveryStepTrigger(), name="vlm")
