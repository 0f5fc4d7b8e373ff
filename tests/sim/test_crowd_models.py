"""Crowd models by name: the registry builds each one and rejects an unknown name in one line."""

import pytest

from huma.sim.config import CrowdConfig, StepConfig
from huma.sim.crowd import CROWD_MODELS, make_crowd


def test_every_registered_crowd_model_builds():
    built = {name: type(make_crowd(CrowdConfig(model=name), StepConfig())).__name__ for name in CROWD_MODELS}
    assert built == {"falcon": "FalconCrowd", "orca": "OrcaCrowd", "static": "StaticCrowd", "replay": "ReplayCrowd"}


def test_unknown_crowd_model_is_a_one_line_error():
    with pytest.raises(ValueError) as err:
        make_crowd(CrowdConfig(model="swarm"), StepConfig())
    assert str(err.value) == "unknown crowd model 'swarm'; expected falcon, orca, static or replay"
