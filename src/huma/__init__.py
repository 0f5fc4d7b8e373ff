"""huma: hybrid social robot navigation (RL policy + conditionally consulted VLM).

Importing huma registers the gymnasium environment ``huma/SocialNav-v0`` by its entry-point
string, so nothing heavier than gymnasium's registry is imported here.
"""

__version__ = "0.1.0"

ENV_ID = "huma/SocialNav-v0"


def _register_env() -> None:
    from gymnasium.envs.registration import register, registry

    if ENV_ID not in registry:  # a second import (a reload) must not make gymnasium warn about overriding
        register(id=ENV_ID, entry_point="huma.sim.env:SocialNavEnv")


_register_env()
