"""Score policies composed of existing ones, to find a target worth distilling into one student.

``ensemble``: the argmax of RL students' weighted mean log-probabilities. Weight averages (`huma
rl soup`) of two students land on the SR-for-PSC curve between them; an ensemble keeps each
member's own LSTM and mixes their decisions instead (optionally with other weights, or a bias
towards FORWARD, while anything near shows in the depth image), so it can do what no average
of their weights does. Every member sees the executed action as its previous action. An
ensemble uses only the robot's own observations, so one network could be fitted to it exactly.

``switch``: a privileged labeller that follows A* while everyone is farther than ``--radius``
and the four-action teacher otherwise. The teacher's finished episodes take about twice A*'s
steps and the students inherit that (docs/rl-experiments.md, "Why the PSC stays low"), while
A*'s quick episodes are what give it its PSC; this labeller keeps A*'s routes wherever people do
not call for the teacher. Results and commands: docs/rl-experiments.md, "Composite policies".

    python experiments/composite_eval.py ensemble --member W1 --member W2 [--weights 0.5 0.5] \
        [--near-weights 0 1] [--near-forward-bias 0.5] [--near-depth 1.5] --episodes SET --out DIR
    python experiments/composite_eval.py switch --radius 2 [--teacher FIELD=VALUE ...] --episodes SET --out DIR
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from huma.actions import Action
from huma.bench.runner import PolicySpec, evaluate, summarize
from huma.bench.sets import load_episode_set
from huma.config import make_world_config, parse_field_overrides
from huma.policies.astar import AStarPolicy
from huma.policies.rl import RLPolicy, obs_to_tensors
from huma.policies.teacher import TeacherConfig, TeacherPolicy

HORIZON_ROWS = (0.3125, 0.5625)  # image rows around the horizon, above the floor (40-72 of 128)


class EnsemblePolicy:
    """Members' log-probabilities, weighted and summed; the argmax is executed by all of them."""

    name = "rl-ensemble"

    def __init__(self, members: list[str], weights: list[float], near_weights: list[float] | None = None,
                 near_depth: float = 1.5, near_forward_bias: float = 0.0):
        self.members = [RLPolicy.load(m, deterministic=True) for m in members]
        self.weights = torch.tensor(weights, dtype=torch.float32)
        self.near_weights = torch.tensor(near_weights if near_weights else weights, dtype=torch.float32)
        self.near_depth_m = near_depth
        self.near_depth = 0.0  # in the depth image's units (metres / the camera's range), set by reset
        self.near_forward_bias = near_forward_bias
        self._hidden = [m.net.initial_hidden(1) for m in self.members]
        self._prev = torch.zeros(1, dtype=torch.long)
        self._mask = torch.zeros(1)

    def reset(self, env_info: dict) -> None:
        self.near_depth = self.near_depth_m / env_info["config"].camera.max_depth
        for h in self._hidden:
            h.zero_()
        self._prev.zero_()
        self._mask.zero_()

    def log_probs(self, obs: dict) -> torch.Tensor:
        """(members, actions) log-probabilities; each member's LSTM state moves one step."""
        depth, goal = obs_to_tensors({k: np.asarray(obs[k])[None] for k in ("depth", "pointgoal")})
        rows = []
        for member, hidden in zip(self.members, self._hidden):
            out = member.net(depth, goal, self._prev, self._mask, hidden)
            hidden.copy_(out.hidden)
            rows.append(F.log_softmax(out.logits[0], -1))
        return torch.stack(rows)

    @torch.inference_mode()
    def act(self, obs: dict, info: dict | None = None) -> Action:
        depth = np.asarray(obs["depth"])
        rows = depth[int(HORIZON_ROWS[0] * len(depth)):int(HORIZON_ROWS[1] * len(depth))]
        near = float(rows.min()) < self.near_depth
        weights = self.near_weights if near else self.weights
        scores = (weights[:, None] * self.log_probs(obs)).sum(0)
        if near:
            scores[int(Action.FORWARD)] += self.near_forward_bias
        action = int(scores.argmax())
        self._prev.fill_(action)
        self._mask.fill_(1.0)
        return Action(action)


class SwitchLabeller:
    """A* while nobody is within ``radius`` metres, the four-action teacher otherwise.

    Both run every step, so each keeps its own memory (A*'s turn history, the teacher's stall
    and detour counters), and the teacher is told the executed action."""

    name = "switch"

    def __init__(self, radius: float, teacher: dict):
        self.radius = radius
        self.astar = AStarPolicy()
        self.teacher = TeacherPolicy(TeacherConfig(**{"actions": "rl", **teacher}))
        self.last = -1

    def reset(self, env_info: dict) -> None:
        self.astar.reset(env_info)
        self.teacher.reset(env_info)
        self.last = -1

    def act(self, obs: dict, info: dict) -> Action:
        world = info["world"]
        nearest = np.min(np.linalg.norm(world.human_positions - world.robot_position, axis=-1), initial=np.inf)
        by_teacher = self.teacher.act({**obs, "last_action": self.last}, info)
        by_astar = self.astar.act(obs, info)
        action = by_teacher if nearest < self.radius else by_astar
        self.last = int(action)
        return action


@dataclass(frozen=True)
class CompositeSpec(PolicySpec):
    def build(self):
        return (EnsemblePolicy if self.name == "rl-ensemble" else SwitchLabeller)(**self.kwargs)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    e = sub.add_parser("ensemble", help="a weighted ensemble of RL students")
    e.add_argument("--member", action="append", required=True, help="inference weights (repeatable)")
    e.add_argument("--weights", type=float, nargs="+", help="one per member (default: equal)")
    e.add_argument("--near-weights", type=float, nargs="+",
                   help="the weights used instead while anything in the horizon rows is nearer than --near-depth")
    e.add_argument("--near-depth", type=float, default=1.5, help="metres")
    e.add_argument("--near-forward-bias", type=float, default=0.0,
                   help="added to FORWARD's score while something is nearer than --near-depth")
    s = sub.add_parser("switch", help="A* far from people, the four-action teacher near them")
    s.add_argument("--radius", type=float, default=2.0, help="metres to the nearest person")
    s.add_argument("--teacher", action="append", default=[], metavar="FIELD=VALUE", help="a TeacherConfig field")
    for q in (e, s):
        q.add_argument("--episodes", required=True, help="an episode set name or file")
        q.add_argument("--out", required=True, help="results folder (resumable, as huma eval --out)")
        q.add_argument("--workers", type=int, default=2)
    a = p.parse_args()
    if a.command == "ensemble":
        weights = a.weights or [1.0 / len(a.member)] * len(a.member)
        for flag, values in (("--weights", weights), ("--near-weights", a.near_weights or weights)):
            if len(values) != len(a.member):
                p.error(f"{flag}: {len(values)} values for {len(a.member)} members")
        spec = CompositeSpec("rl-ensemble", {"members": a.member, "weights": weights,
                                             "near_weights": a.near_weights, "near_depth": a.near_depth,
                                             "near_forward_bias": a.near_forward_bias})
    else:
        teacher = parse_field_overrides(a.teacher, TeacherConfig, "--teacher", "w_ps=3")
        spec = CompositeSpec("switch", {"radius": a.radius, "teacher": teacher})
    rows = evaluate(spec, load_episode_set(a.episodes), make_world_config(), a.out, workers=a.workers)
    summary = summarize(rows)
    print(" / ".join(f"{k} {summary[k]:.2f}" for k in ("SR", "SPL", "PSC", "H-Coll")))


if __name__ == "__main__":
    main()
