"""The one small policy protocol shared by baselines, the RL policy, the VLM and the hybrid,
and the registry that builds any of them by name."""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Callable, Protocol, runtime_checkable

from huma.actions import Action
from huma.errors import HumaError


@runtime_checkable
class Policy(Protocol):
    """``reset`` at the start of an episode, then ``act`` once per step.

    ``obs`` is the gymnasium observation dict; ``info`` carries the privileged state, and
    ``info["world"]`` a ``WorldState`` snapshot for privileged planners (the driving loop adds
    it: ``SocialNavEnv.policy_info``). Stateful policies (an LSTM, a plan queue) keep their
    state inside.
    """

    name: str

    def reset(self, env_info: dict) -> None: ...

    def act(self, obs: dict, info: dict) -> Action: ...


@dataclass(frozen=True)
class PolicyEntry:
    """A policy by name: where its factory lives (``module:attribute``) and what it is.

    The factory is imported only when the policy is built, so ``huma --help`` stays quick and a
    policy in a higher layer (the hybrid) is named here without this package importing it.
    """

    name: str
    factory: str
    summary: str

    def load(self) -> Callable[..., Policy]:
        module, _, attribute = self.factory.partition(":")
        return getattr(importlib.import_module(module), attribute)


POLICIES: dict[str, PolicyEntry] = {
    entry.name: entry
    for entry in (
        PolicyEntry("astar", "huma.policies.astar:AStarPolicy", "Falcon's A* on the known map"),
        PolicyEntry("orca", "huma.policies.orca:OrcaPolicy", "Falcon's ORCA baseline"),
        PolicyEntry("teacher", "huma.policies.teacher:TeacherPolicy", "the privileged social planner"),
        PolicyEntry("explorer", "huma.policies.explorer:ExplorerPolicy", "the teacher on the map seen so far"),
        PolicyEntry("rl", "huma.rl.policy:make_rl_policy", "the trained RL policy"),
        PolicyEntry("huma", "huma.hybrid.controller:make_huma_policy", "the HUMA hybrid"),
        PolicyEntry("vlm", "huma.hybrid.vlm_policy:make_vlm_policy", "the reasoner alone"),
    )
}
POLICY_NAMES = tuple(POLICIES)


def make_policy(name: str, **kwargs) -> Policy:
    """Build a policy by name; keyword arguments go to its factory."""
    if name not in POLICIES:
        raise HumaError(f"unknown policy {name!r}; expected one of {', '.join(POLICY_NAMES)}")
    return POLICIES[name].load()(**kwargs)
