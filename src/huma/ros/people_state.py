"""The simulator's people state on the wire (``TopicNames.people_state``, simulator only).

``huma ros sim`` knows what no people tracker does: each person's true velocity, walking speed
and remaining path, which the privileged planners read from ``info["world"]`` in-process
(``huma.sim.world.WorldState``). Each step it sends them as one ``std_msgs/String``, a JSON
object stamped with the step's stamp (docs/ros.md, "The people-state topic (simulator only)"):

    {"stamp_ns": 1250000000, "velocities": [[vx, vy], ...], "speeds": [s, ...],
     "paths": [[[x, y], ...], ...]}

one entry per person, in the order of the step's ``PoseArray``. JSON floats round-trip exactly,
so the node can give a policy the simulator's own values.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from huma.errors import InputError
from huma.ros.msgs import String


@dataclass(frozen=True)
class PeopleState:
    """One step's privileged people state: (K, 2) velocities, (K,) speeds, K paths (N_i, 2)."""

    stamp_ns: int
    velocities: np.ndarray
    speeds: np.ndarray
    paths: list[np.ndarray]


def people_state_message(state, stamp_ns: int) -> String:
    """A ``WorldState``'s people velocities, speeds and paths, stamped ``stamp_ns``."""
    return String(data=json.dumps({
        "stamp_ns": int(stamp_ns),
        "velocities": np.asarray(state.human_velocities, dtype=np.float64).reshape(-1, 2).tolist(),
        "speeds": np.asarray(state.human_speeds, dtype=np.float64).reshape(-1).tolist(),
        "paths": [np.asarray(p, dtype=np.float64).reshape(-1, 2).tolist() for p in state.human_paths],
    }))


def _short(value) -> str:
    """``value`` for an error line: its JSON, cut to 60 characters."""
    text = json.dumps(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _array(value, shape_name: str, ndim: int, topic: str, field: str) -> np.ndarray:
    """``value`` as a finite float array of ``ndim`` dimensions (last one 2 when ``ndim`` is 2)."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(topic, field, shape_name, _short(value)) from None
    if array.size == 0:
        array = array.reshape((0, 2) if ndim == 2 else (0,))
    if array.ndim != ndim or (ndim == 2 and array.shape[1] != 2) or not np.isfinite(array).all():
        raise InputError(topic, field, shape_name + " of finite numbers", _short(value))
    return array


def read_people_state(msg: String, topic: str = "people_state") -> PeopleState:
    """The message's ``PeopleState``; anything malformed raises ``InputError`` naming the field."""
    try:
        data = json.loads(msg.data)
    except (TypeError, ValueError):
        raise InputError(topic, None, "not a JSON message") from None
    if not isinstance(data, dict):
        raise InputError(topic, None, "not a JSON object")
    stamp = data.get("stamp_ns")
    if isinstance(stamp, bool) or not isinstance(stamp, int) or stamp < 0:
        raise InputError(topic, "stamp_ns", "a non-negative integer (ns)", _short(stamp))
    velocities = _array(data.get("velocities"), "a list of [vx, vy]", 2, topic, "velocities")
    speeds = _array(data.get("speeds"), "a list of speeds", 1, topic, "speeds")
    paths = data.get("paths")
    if not isinstance(paths, list):
        raise InputError(topic, "paths", "a list of paths", _short(paths))
    paths = [_array(p, "a list of [x, y]", 2, topic, f"paths[{i}]") for i, p in enumerate(paths)]
    if any(len(p) == 0 for p in paths):
        raise InputError(topic, "paths", "paths of at least one point (the person's position)")
    if not len(velocities) == len(speeds) == len(paths):
        raise InputError(topic, None, f"needs a velocity, a speed and a path per person, got "
                                      f"{len(velocities)}, {len(speeds)} and {len(paths)}")
    return PeopleState(stamp, velocities, speeds, paths)
