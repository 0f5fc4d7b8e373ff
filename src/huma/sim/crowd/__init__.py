"""Pluggable crowd models (see docs/architecture.md for the interface), built by name from ``CROWD_MODELS``."""

from __future__ import annotations

import importlib

from huma.sim.config import CrowdConfig, StepConfig

# name -> the model's class (``module:attribute``), imported only when that model is built
CROWD_MODELS = {
    "falcon": "huma.sim.crowd.falcon:FalconCrowd",
    "orca": "huma.sim.crowd.orca:OrcaCrowd",
    "static": "huma.sim.crowd.base:StaticCrowd",
    "replay": "huma.sim.crowd.replay:ReplayCrowd",
}


def make_crowd(config: CrowdConfig, step: StepConfig):
    """Build the crowd model named by ``config.model``."""
    if config.model not in CROWD_MODELS:
        *others, last = CROWD_MODELS
        raise ValueError(f"unknown crowd model {config.model!r}; expected {', '.join(others)} or {last}")
    module, _, attribute = CROWD_MODELS[config.model].partition(":")
    return getattr(importlib.import_module(module), attribute)(config, step)
