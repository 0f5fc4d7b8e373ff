"""The privileged social planner ("teacher"): the oracle, the BC expert and the VLM labeller.

It knows every human's position, speed and remaining waypoints, and every step it scores a
lattice of short action sequences (horizon 8) by rolling the robot's kinematics forward against
the humans' predicted motion along their paths:

    cost(seq) = w_goal · mean_k d_geo(k)                         progress to the goal, soonest
                                                                 (0 once within 0.2 m)
              + Σ_k γ^k Σ_i [ w_prox · exp(−d_ik)   if d_ik < 2 m        proximity
                            + w_ps · (1 − d_ik)      if d_ik < 1 m        personal space
                            + w_coll                 if d_ik < 0.55 + m + g·k ] collision (+margin)
              + w_wall · (blocked moves)
              + w_arrive · mean_k [not yet within 0.9 · success distance]   time to the goal

(people count only up to the step a sequence arrives: the robot stops there and the episode ends)
and executes the first action of the cheapest sequence (receding horizon, replanning every
step). ``plan(state, n, previous)`` returns the first n actions for the VLM's plan labels.

**Near-ties are broken canonically.** Many first actions are within a hair of the optimum (turn
left now or after one step forward, wait one step or two). Among the first actions whose best
sequence costs at most ``keep_tolerance`` more than the optimum, and of those the ones that
arrive soonest, the teacher keeps its previous action, else takes the greedy path-following
sequence's first action, else prefers FORWARD, PAUSE, LEFT, RIGHT, BACKWARD in that order; the
plan is that action's cheapest sequence. (Within a step or two of the goal every sequence's mean
distance is tiny, so turning first is a near-tie of driving in; without the soonest-arrival
filter the kept turn swung the robot between two headings beside the goal until the step limit,
issue 32 in docs/benchmark.md.) This hysteresis stops left-right dithering, and it makes the
label a function of what a robot knows (its own last action, its global path) rather than of
sub-centimetre cost differences: on 14,000
switch moments a random-forest probe of the first action from the telemetry and the last action
reached 0.72 held-out accuracy with ties broken this way and 0.56 with the plain argmin.

Falcon's people stand still once they reach their last waypoint, often in a corridor or a
door. When the robot has made no progress for ``stall_steps`` steps, the teacher plans for a
while on a detour field: the goal's geodesic field with every nearby person blocked by a disk
of 0.7 m, so it takes another route instead of waiting forever; if there is none, it squeezes
past with no collision margin (but never closer than the 0.55 m contact distance).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numba import njit

from huma.actions import Action, last_action_from_obs
from huma.sim.config import parse_field_overrides
from huma.errors import HumaError
from huma.policies.astar import AStarPolicy, goal_field, next_path_point
from huma.sim import geodesic
from huma.sim.episodes import wrap_angle
from huma.sim.world import segment_clear


@dataclass(frozen=True)
class TeacherConfig:
    horizon: int = 8
    w_goal: float = 1.0
    w_prox: float = 0.05
    w_ps: float = 1.0
    w_coll: float = 50.0
    collision_margin: float = 0.15
    # Metres added to the collision margin per horizon step: the predicted positions further ahead
    # are trusted less, so the plan keeps out of where a person may be in a second or two rather
    # than turning in place and counting on them to pass (a student that cannot predict them is
    # bumped doing that; docs/rl-experiments.md, "Who walks into whom"). 0 (off) for the recorded rows.
    margin_growth: float = 0.0
    w_wall: float = 0.05
    gamma: float = 0.9
    actions: str = "all"  # "all" (six actions) or "rl" (STOP/FORWARD/LEFT/RIGHT, for BC)
    keep_tolerance: float = 0.05  # cost slack within which near-optimal first actions count as ties
    stall_steps: int = 15
    detour_steps: int = 40
    detour_radius: float = 0.7
    detour_range: float = 4.0
    # Off for the teacher (its recorded benchmark rows and VLM labels use 0): the soonest-arrival
    # near-tie rule (module docstring) already ends the turn-in-place loop beside the goal.
    w_arrive: float = 0.0
    # "all": the teacher knows every person. "seen": only those the robot's camera shows now (in
    # its field of view and range, with a clear line of sight) or showed within ``memory_steps``,
    # a labeller limited to the people a depth-only student can have observed.
    people: str = "all"
    memory_steps: int = 20


def parse_teacher_overrides(pairs: list[str]) -> dict:
    """``["w_ps=3", "actions=rl"]`` -> ``{"w_ps": 3.0, "actions": "rl"}``: ``huma eval --teacher``.

    A labelling variant studied in docs/rl-experiments.md (politer weights, the students' four
    actions, a teacher that knows only the people it saw) is then one command.
    """
    return parse_field_overrides(pairs, TeacherConfig, "--teacher", "w_ps=3")


def candidate_sequences(horizon: int, allow_wait: bool) -> np.ndarray:
    """The action lattice: turn-then-go, go-turn-go, waiting and backing off."""
    F, L, R, P, B = Action.FORWARD, Action.LEFT, Action.RIGHT, Action.PAUSE, Action.BACKWARD
    seqs = []
    for j in range(-6, 7):
        turn = [L] * j if j > 0 else [R] * (-j)
        seqs.append((turn + [F] * horizon)[:horizon])
    for f in (1, 2, 3, 4):
        for j in (-4, -3, -2, -1, 1, 2, 3, 4):
            turn = [L] * j if j > 0 else [R] * (-j)
            seqs.append(([F] * f + turn + [F] * horizon)[:horizon])
    for j in (-9, 9, -12, 12, 18):
        turn = [L] * j if j > 0 else [R] * (-j)
        seqs.append((turn + [F] * horizon)[:horizon])
    if allow_wait:
        for k in (1, 2, 4, horizon):
            seqs.append(([P] * k + [F] * horizon)[:horizon])
        seqs.append([B] * 2 + [P] * (horizon - 2))
        seqs.append([B] + [P] * (horizon - 1))
    return np.array([[int(a) for a in s] for s in seqs], dtype=np.int64)


@njit(cache=True)
def rollout_robot(seqs, x, y, yaw, fwd, back, turn, mask, res, ox, oy):
    """Robot poses after each action of each sequence (block on walls), and blocked flags."""
    c, h = seqs.shape
    pos = np.empty((c, h, 2))
    blocked = np.zeros((c, h), dtype=np.bool_)
    rows, cols = mask.shape
    for s in range(c):
        px, py, th = x, y, yaw
        for k in range(h):
            a = seqs[s, k]
            if a == 2:
                th += turn
            elif a == 3:
                th -= turn
            elif a == 1 or a == 4:
                d = fwd if a == 1 else -back
                nx, ny = px + d * np.cos(th), py + d * np.sin(th)
                ok = True
                for m in range(1, 6):
                    t = m / 5.0
                    j = int(np.floor((px + (nx - px) * t - ox) / res))
                    i = int(np.floor((py + (ny - py) * t - oy) / res))
                    if i < 0 or j < 0 or i >= rows or j >= cols or not mask[i, j]:
                        ok = False
                        break
                if ok:
                    px, py = nx, ny
                else:
                    blocked[s, k] = True
            pos[s, k, 0] = px
            pos[s, k, 1] = py
    return pos, blocked


def predict_humans(state, horizon: int) -> np.ndarray:
    """(K, H, 2) positions along each human's remaining path at its current walking speed."""
    k = len(state.human_positions)
    out = np.zeros((k, horizon, 2))
    dt = state.config.step.dt
    for i in range(k):
        path = state.human_paths[i] if i < len(state.human_paths) else state.human_positions[i][None]
        speed = float(np.hypot(*state.human_velocities[i]))
        if speed < 1e-3 and len(path) > 1:
            speed = state.human_speeds[i] if state.human_speeds is not None else 0.5
        seg = np.diff(path, axis=0)
        lengths = np.hypot(seg[:, 0], seg[:, 1]) if len(seg) else np.zeros(0)
        cum = np.concatenate([[0.0], np.cumsum(lengths)])
        for t in range(horizon):
            s = speed * dt * (t + 1)
            if len(seg) == 0 or s >= cum[-1]:
                out[i, t] = path[-1]
                continue
            m = int(np.searchsorted(cum, s, side="right") - 1)
            frac = (s - cum[m]) / max(lengths[m], 1e-9)
            out[i, t] = path[m] + frac * seg[m]
    return out


class TeacherPolicy(AStarPolicy):
    """The ``teacher`` policy."""

    name = "teacher"

    def __init__(self, config: TeacherConfig | None = None, **overrides):
        super().__init__()
        self.config = config or TeacherConfig(**overrides)
        if self.config.people not in ("all", "seen"):
            raise HumaError(f"TeacherConfig.people must be 'all' or 'seen', got {self.config.people!r}")
        if self.config.actions not in ("all", "rl"):
            raise HumaError(f"TeacherConfig.actions must be 'all' or 'rl', got {self.config.actions!r}")
        self.seqs = candidate_sequences(self.config.horizon, self.config.actions == "all")
        self.reset({})

    def reset(self, env_info: dict) -> None:
        super().reset(env_info)
        self._previous: Action | None = None
        self._best, self._stall, self._detour, self._detour_left = np.inf, 0, None, 0
        self._squeeze = False
        self._last_seen: dict[int, int] = {}  # person index -> the step the camera last showed them

    def observed(self, state):
        """``state`` with only the people this teacher may know about (``TeacherConfig.people``)."""
        if self.config.people == "all" or len(state.human_positions) == 0:
            return state
        cam, s = state.config.camera, state.scene
        for i, h in enumerate(state.human_positions):
            v = h - state.robot_position
            bearing = wrap_angle(math.atan2(v[1], v[0]) - state.robot_yaw)
            if (abs(bearing) <= math.radians(cam.hfov_deg) / 2 and np.hypot(*v) <= cam.max_depth
                    and segment_clear(s.free, s.resolution, s.origin[0], s.origin[1], *state.robot_position, *h)):
                self._last_seen[i] = state.steps
        keep = sorted(i for i, t in self._last_seen.items() if state.steps - t <= self.config.memory_steps)
        speeds = state.human_speeds[keep] if state.human_speeds is not None else None
        paths = [state.human_paths[i] for i in keep] if len(state.human_paths) == len(state.human_positions) else []
        return replace(state, human_positions=state.human_positions[keep], human_velocities=state.human_velocities[keep],
                       human_paths=paths, human_speeds=speeds)

    def _detour_field(self, state) -> geodesic.GeodesicField | None:
        """The goal field with nearby people blocked, or None when that cuts off the goal."""
        s = state.scene
        humans = state.human_positions
        near = humans[np.linalg.norm(humans - state.robot_position, axis=1) < self.config.detour_range]
        if len(near) == 0:
            return None
        rows, cols = s.shape
        ys = s.origin[1] + (np.arange(rows) + 0.5) * s.resolution
        xs = s.origin[0] + (np.arange(cols) + 0.5) * s.resolution
        blocked = np.zeros(s.shape, bool)
        for h in near:
            blocked |= (xs[None, :] - h[0]) ** 2 + (ys[:, None] - h[1]) ** 2 < self.config.detour_radius**2
        field = geodesic.distance_field(s.navigable & ~blocked, s.resolution, s.origin, state.goal_position)
        return field if np.isfinite(field.sample(*state.robot_position)) else None

    def _goal_field(self, state, geo_now: float) -> geodesic.GeodesicField | None:
        """Track progress; switch to a detour field after a stall (None: the plain goal field)."""
        if geo_now < self._best - 0.05:
            self._best, self._stall = geo_now, 0
        else:
            self._stall += 1
        if self._detour_left > 0:
            self._detour_left -= 1
            return self._detour
        self._squeeze = False
        if self._stall >= self.config.stall_steps:
            self._stall = 0
            self._detour = self._detour_field(state)
            self._detour_left = self.config.detour_steps
            self._squeeze = self._detour is None
            return self._detour
        return None

    def scores(self, state, seqs: np.ndarray, field: geodesic.GeodesicField | None = None) -> np.ndarray:
        """Each sequence's cost (the module docstring's formula)."""
        return self.scores_and_arrivals(state, seqs, field)[0]

    def scores_and_arrivals(self, state, seqs: np.ndarray, field: geodesic.GeodesicField | None = None
                            ) -> tuple[np.ndarray, np.ndarray]:
        """Each sequence's cost, and how many of its actions come before it arrives within
        0.9 · success distance of the goal (the horizon when it does not)."""
        c = self.config
        cfg = state.config
        s = state.scene
        pos, blocked = rollout_robot(
            seqs, float(state.robot_position[0]), float(state.robot_position[1]), float(state.robot_yaw),
            cfg.step.forward_m, cfg.step.backward_m, cfg.step.turn_rad, s.navigable, s.resolution,
            s.origin[0], s.origin[1],
        )
        field = goal_field(state) if field is None else field
        n_seq, horizon = seqs.shape
        geo = field.sample_many(pos.reshape(-1, 2))
        geo = np.where(np.isfinite(geo), geo, 100.0).reshape(n_seq, horizon)
        arrived = np.maximum.accumulate(geo < cfg.success_distance * 0.9, axis=1)
        geo = np.where(arrived, 0.0, geo)
        cost = c.w_goal * geo.mean(axis=1) + c.w_wall * blocked.sum(axis=1) + c.w_arrive * (1.0 - arrived.mean(axis=1))
        arrivals = np.where(arrived.any(axis=1), arrived.argmax(axis=1), horizon)
        if len(state.human_positions):
            humans = predict_humans(state, horizon)  # (K, H, 2)
            d = np.linalg.norm(pos[:, None, :, :] - humans[None], axis=-1)  # (C, K, H)
            # the robot stops on arriving and the episode ends: people count until then
            disc = c.gamma ** np.arange(horizon) * (np.arange(horizon) <= arrivals[:, None])  # (C, H)
            risk = (
                c.w_prox * np.where(d < 2.0, np.exp(-d), 0.0)
                + c.w_ps * np.clip(1.0 - d, 0.0, None)
                + c.w_coll * (d < cfg.human_collision_distance + self._margins(horizon))
            )
            cost += (risk * disc[:, None, :]).sum(axis=(1, 2))
        return cost, arrivals

    def _margins(self, horizon: int) -> np.ndarray | float:
        """The collision margin at each horizon step (squeezing past: 2 cm, no growth)."""
        c = self.config
        if self._squeeze:
            return 0.02
        return c.collision_margin + c.margin_growth * np.arange(horizon)

    def plan(self, state, n: int, field: geodesic.GeodesicField | None = None,
             previous: Action | None = None) -> list[Action]:
        """The first ``n`` actions of the chosen sequence (STOP first when at the goal).

        ``previous``: the robot's last action, kept when it is a near-tie (module docstring).
        """
        goal_geo = goal_field(state).sample(*state.robot_position)
        if goal_geo <= self.stop_distance:
            return [Action.STOP] * n
        seqs = self.seqs
        # the greedy path-following sequence joins the lattice so free space stays efficient
        greedy = self._greedy_sequence(state, field)
        seqs = np.vstack([greedy[None], seqs])
        costs, arrivals = self.scores_and_arrivals(state, seqs, field)
        best = seqs[choose_sequence(costs, seqs[:, 0], previous, self.config.keep_tolerance, arrivals)]
        out = [Action(int(a)) for a in best[:n]]
        while len(out) < n:
            out.append(Action.FORWARD)
        return out

    def _greedy_sequence(self, state, field=None) -> np.ndarray:
        target = next_path_point(state, field)
        d = target - state.robot_position
        err = math.atan2(d[1], d[0]) - state.robot_yaw
        err = (err + math.pi) % (2 * math.pi) - math.pi
        turns = int(round(abs(err) / state.config.step.turn_rad))
        turn = Action.LEFT if err > 0 else Action.RIGHT
        h = self.config.horizon
        return np.array(([int(turn)] * turns + [int(Action.FORWARD)] * h)[:h], dtype=np.int64)

    def act(self, obs: dict, info: dict) -> Action:
        """The first planned action. The near-tie rule keeps the robot's last executed action:
        ``obs["last_action"]`` when the caller reports it (a DAgger student or a hybrid may have
        executed something else), else the teacher's own last choice."""
        if info["geodesic_to_goal"] <= self.stop_distance:
            return Action.STOP
        state = self.observed(info["world"])
        previous = last_action_from_obs(obs) if "last_action" in obs else self._previous
        self._previous = self.plan(state, 1, self._goal_field(state, info["geodesic_to_goal"]), previous)[0]
        return self._previous


TIE_PREFERENCE = (Action.FORWARD, Action.PAUSE, Action.LEFT, Action.RIGHT, Action.BACKWARD, Action.STOP)


def choose_sequence(costs: np.ndarray, first_actions: np.ndarray, previous: Action | None, tolerance: float,
                    arrivals: np.ndarray | None = None) -> int:
    """Index of the sequence to execute; row 0 is the greedy path-following one.

    The near-ties are the sequences within ``tolerance`` of the optimum and, given ``arrivals``
    (each sequence's actions before it reaches the goal), only those of them that arrive
    soonest. Among their first actions: the previous action, else the greedy sequence's first
    action, else ``TIE_PREFERENCE`` order; then that action's cheapest near-tie.
    """
    near = costs <= costs.min() + tolerance
    if arrivals is not None:
        near &= arrivals == arrivals[near].min()
    candidates = set(int(a) for a in first_actions[near])
    order = ([int(previous)] if previous is not None else []) + [int(first_actions[0])] + [int(a) for a in TIE_PREFERENCE]
    chosen = next(a for a in order if a in candidates)
    masked = np.where(near & (first_actions == chosen), costs, np.inf)
    return int(np.argmin(masked))
