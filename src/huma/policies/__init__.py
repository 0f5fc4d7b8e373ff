"""Policies by name: ``make_policy("astar")``, ``"orca"``, ``"teacher"``, ``"explorer"``, ``"rl"``, ``"huma"``, ``"vlm"``."""

from __future__ import annotations

from huma.errors import HumaError
from huma.policies.base import Policy

POLICY_NAMES = ("astar", "orca", "teacher", "explorer", "rl", "huma", "vlm")


def make_policy(name: str, **kwargs) -> Policy:
    """Build a policy by name; keyword arguments go to its constructor."""
    if name == "astar":
        from huma.policies.astar import AStarPolicy

        return AStarPolicy(**kwargs)
    if name == "orca":
        from huma.policies.orca import OrcaPolicy

        return OrcaPolicy(**kwargs)
    if name == "teacher":
        from huma.policies.teacher import TeacherPolicy

        return TeacherPolicy(**kwargs)
    if name == "explorer":
        from huma.policies.explorer import ExplorerPolicy

        return ExplorerPolicy(**kwargs)
    if name == "rl":
        from huma.policies.rl import make_rl_policy

        return make_rl_policy(**kwargs)
    if name == "huma":
        from huma.policies.huma import make_huma_policy

        return make_huma_policy(**kwargs)
    if name == "vlm":
        from huma.policies.vlm import make_vlm_policy

        return make_vlm_policy(**kwargs)
    raise HumaError(f"unknown policy {name!r}; expected one of {', '.join(POLICY_NAMES)}")


__all__ = ["Policy", "make_policy", "POLICY_NAMES"]
