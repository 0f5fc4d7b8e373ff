"""Pluggable crowd models (see docs/architecture.md for the interface)."""

from __future__ import annotations

from huma.sim.config import CrowdConfig, StepConfig


def make_crowd(config: CrowdConfig, step: StepConfig):
    """Build the crowd model named by ``config.model``."""
    if config.model == "falcon":
        from huma.sim.crowd.falcon import FalconCrowd

        return FalconCrowd(config, step)
    if config.model == "orca":
        from huma.sim.crowd.orca import OrcaCrowd

        return OrcaCrowd(config, step)
    if config.model == "static":
        from huma.sim.crowd.base import StaticCrowd

        return StaticCrowd(config, step)
    if config.model == "replay":
        from huma.sim.crowd.replay import ReplayCrowd

        return ReplayCrowd(config, step)
    raise ValueError(f"unknown crowd model {config.model!r}; expected falcon, orca, static or replay")
