"""The discrete action set shared by every policy, the simulator, the VLM and the robot.

The order is Falcon's (``habitat/gym/gym_wrapper.py``): STOP=0, FORWARD=1, LEFT=2, RIGHT=3,
then the optional BACKWARD=4 and PAUSE=5 added for RoboSense phase 2. The RL policy uses the
first four; the VLM and the robot use all six.
"""

from __future__ import annotations

from collections.abc import Mapping
from enum import IntEnum
from typing import Any

import numpy as np


class Action(IntEnum):
    STOP = 0
    FORWARD = 1
    LEFT = 2
    RIGHT = 3
    BACKWARD = 4
    PAUSE = 5

    @property
    def token(self) -> str:
        """The VLM text token, e.g. ``[FORWARD]``."""
        return f"[{self.name}]"


RL_ACTIONS: tuple[Action, ...] = (Action.STOP, Action.FORWARD, Action.LEFT, Action.RIGHT)
NUM_RL_ACTIONS = len(RL_ACTIONS)


def last_action_from_obs(obs: Mapping[str, Any]) -> Action | None:
    """``obs["last_action"]``: the robot's last executed action (an ``Action`` or its int; None or
    a negative value at the start of an episode, and None when the key is absent)."""
    value = obs.get("last_action")
    if value is None or int(np.asarray(value).reshape(-1)[0]) < 0:
        return None
    code = int(np.asarray(value).reshape(-1)[0])
    if code not in {int(a) for a in Action}:
        from huma.errors import HumaError

        raise HumaError(f"observation['last_action']: expected an action code 0..{len(Action) - 1}, got {code}")
    return Action(code)
