"""Frozen configuration dataclasses and the named presets.

Step sizes (see docs/simulator.md, "the Falcon step-size ambiguity"): Falcon's config integrates
25 "m/s" and 10 "°/s" over ``1/ctrl_freq = 1/120`` s, i.e. 0.208 m and 4.77° per step, while
classic Habitat PointNav uses 0.25 m and 10°. huma defaults to the classic values with a 0.25 s
control period (1 m/s, 40°/s) and ships both as step presets; every result records which was used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

from huma.actions import Action
from huma.errors import HumaError
from huma.sim.render import DepthCamera


@dataclass(frozen=True)
class StepConfig:
    """Discrete action magnitudes and the control period."""

    forward_m: float = 0.25
    backward_m: float = 0.25
    turn_deg: float = 10.0
    dt: float = 0.25

    @property
    def turn_rad(self) -> float:
        return math.radians(self.turn_deg)

    def motion(self, action: Action) -> tuple[float, float]:
        """(forward m, turn rad, positive to the left) of one action: the robot's kinematics."""
        return {Action.FORWARD: (self.forward_m, 0.0), Action.BACKWARD: (-self.backward_m, 0.0),
                Action.LEFT: (0.0, self.turn_rad), Action.RIGHT: (0.0, -self.turn_rad)}.get(Action(int(action)),
                                                                                               (0.0, 0.0))


STEP_PRESETS = {
    "classic": StepConfig(),
    "falcon": StepConfig(forward_m=25.0 / 120.0, backward_m=25.0 / 120.0, turn_deg=10.0 / 120.0 * 180.0 / math.pi, dt=0.25),
}


@dataclass(frozen=True)
class CrowdConfig:
    """Which human model moves the crowd and how fast people walk.

    ``speed_mode='falcon_ratio'`` keeps Falcon's ratio of human to robot step (0.083 / 0.208 = 0.4,
    times a per-episode factor drawn from U(0.8, 1.2)); ``'absolute'`` draws each person's speed
    from U(speed_min, speed_max) m/s. The ``realistic`` preset uses 0.4–1.8 m/s, the 5th–95th
    percentiles of the per-person mean walking speed of 1,516 real ETH/UCY pedestrians
    (``huma pedestrians stats``, docs/realism.md); U(0.4, 1.8) has mean 1.10 against their 1.18.
    """

    model: str = "falcon"
    speed_mode: str = "falcon_ratio"
    speed_ratio: float = 0.4
    speed_factor_range: tuple[float, float] = (0.8, 1.2)
    speed_min: float = 0.8
    speed_max: float = 1.4
    radius: float = 0.3
    height: float = 1.7
    waypoint_tolerance: float = 0.2
    repulsion_range: float = 2.0
    pedestrians: str | None = None  # replay model: a track file or directory


CROWD_PRESETS = {
    "falcon": CrowdConfig(),
    "realistic": CrowdConfig(model="orca", speed_mode="absolute", speed_min=0.4, speed_max=1.8),
}


@dataclass(frozen=True)
class RewardConfig:
    """Falcon's social reward; the defaults are the values of Falcon's ``falcon_task_detail.yaml``."""

    variant: str = "falcon_code"  # or "paper"
    slack: float = 0.002
    progress: float = 1.5
    success: float = 10.0
    human_collision: float = 0.015
    scene_collision: float = 0.005
    proximity: float = 0.003
    proximity_range: float = 2.0
    trajectory: float = 0.0005
    trajectory_radius: float = 0.05
    social_gate_goal_distance: float = 2.0
    # huma's addition, 0 (off) in Falcon's reward: a charge for calling STOP away from the goal.
    # With large proximity charges PPO learns to end episodes early by STOP to dodge them
    # (docs/rl-experiments.md, PS4); at the collision charge it prices that exit alike.
    wrong_stop: float = 0.0


def parse_field_overrides(pairs: list[str], cls: type, flag: str, example: str,
                          reserved: dict[str, str] | None = None) -> dict:
    """``["w_ps=3", "actions=rl"]`` -> ``{"w_ps": 3.0, "actions": "rl"}`` for the dataclass ``cls``.

    Each value takes the type of the field's default, so a variant of a config is one command
    line (``huma eval --teacher``, ``huma train rl --reward``); an unknown field or a value of the
    wrong type is a one-line error naming the flag, the pair and the field. ``reserved`` maps the
    fields that another flag sets to that flag: they are not offered, and naming one says which
    flag to use instead.
    """
    reserved = reserved or {}
    known = {f.name: type(f.default) for f in fields(cls) if f.name not in reserved}
    out: dict = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep or not key:
            raise HumaError(f"{flag} {pair!r}: expected FIELD=VALUE, e.g. {example}")
        if key in reserved:
            raise HumaError(f"{flag} {pair!r}: {key} is set with {reserved[key]}")
        if key not in known:
            raise HumaError(f"{flag} {pair!r}: unknown {cls.__name__} field {key!r}; expected one of "
                            f"{', '.join(sorted(known))}")
        try:
            out[key] = known[key](text)
        except ValueError:
            kind = {int: "an integer", float: "a number"}.get(known[key], "a string")
            raise HumaError(f"{flag} {pair!r}: {key} takes {kind}, got {text!r}") from None
    return out


ROUTE_SOURCES = ("none", "known", "online")


@dataclass(frozen=True)
class WorldConfig:
    """Everything that defines how one world steps (robot, crowd, sensors, episode rules)."""

    step: StepConfig = field(default_factory=StepConfig)
    crowd: CrowdConfig = field(default_factory=CrowdConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    camera: DepthCamera = field(default_factory=DepthCamera)
    rgb: bool = False
    robot_radius: float = 0.25
    collision_mode: str = "slide"  # or "block"
    human_collision_distance: float = 0.55
    stop_ends_episode: bool = True
    success_distance: float = 0.2
    max_steps: int = 500
    psc_radius: float = 1.0
    psc_distance: str = "geodesic"  # Falcon's metric; "euclidean" is faster
    route: str = "none"
    """The ``route`` observation (``huma.sim.route``): ``"none"`` (Falcon's observation),
    ``"known"`` (the route on the scene's navigable grid, as A* and a Nav2 robot have it) or
    ``"online"`` (on the map built from depth and odometry so far, unseen space free)."""

    def __post_init__(self) -> None:
        check_choice("collision_mode", self.collision_mode, ("slide", "block"))
        check_choice("psc_distance", self.psc_distance, ("geodesic", "euclidean"))
        check_choice("route", self.route, ROUTE_SOURCES)
        check_choice("crowd.model", self.crowd.model, ("falcon", "orca", "replay", "static"))
        check_choice("crowd.speed_mode", self.crowd.speed_mode, ("falcon_ratio", "absolute"))
        check_choice("reward.variant", self.reward.variant, ("falcon_code", "paper"))
        if self.max_steps < 1:
            raise HumaError(f"max_steps must be >= 1, got {self.max_steps}")


def check_choice(name: str, value, choices) -> None:
    if value not in choices:
        raise HumaError(f"{name} must be one of {', '.join(map(str, choices))}; got {value!r}")


def make_world_config(
    step_preset: str = "classic",
    crowd_preset: str = "falcon",
    crowd_model: str | None = None,
    **overrides,
) -> WorldConfig:
    """Build a ``WorldConfig`` from named presets plus field overrides."""
    check_choice("step preset", step_preset, tuple(STEP_PRESETS))
    check_choice("crowd preset", crowd_preset, tuple(CROWD_PRESETS))
    crowd = CROWD_PRESETS[crowd_preset]
    if crowd_model is not None:
        crowd = replace(crowd, model=crowd_model)
    known = {f.name for f in fields(WorldConfig)}
    unknown = set(overrides) - known
    if unknown:
        raise HumaError(f"unknown world setting(s): {', '.join(sorted(unknown))}")
    return WorldConfig(step=STEP_PRESETS[step_preset], crowd=crowd, **overrides)
