"""DAgger with dataset aggregation (Ross et al. 2011's original loop), as an experiment.

``huma train bc --dagger`` relabels the student's states as it goes and trains on each rollout
twice before discarding it. This script instead keeps every labelled rollout on disk and fits
the student to all of them for several epochs, once per iteration:

    for i = 0, 1, ...:
        collect: π_i drives (its argmax; the teacher's action with probability β), the teacher
                 labels every state; each 128-step rollout of 16 envs becomes one shard
        fit:     π_{i+1} = π_i trained on the shards of iterations 0..i,
                 L = CE(π(·|s_t), a*_t) over whole 128-step sequences (truncated BPTT from the
                 LSTM state the collecting policy had at the shard's first step)

The fit step reuses each sample ~10 times per iteration at ~4,500 samples/s on two AMD cores,
where the simulator labels ~350 samples/s per core, so labels are no longer the bottleneck.
Results and the exact commands: docs/rl-experiments.md, "DAgger with dataset aggregation".

    python experiments/aggregated_dagger.py collect --weights W --episodes E --out DIR --seed S [--privileged]
    python experiments/aggregated_dagger.py fit (--init W | --scratch small [--hidden-size N]) [--data DIR...] [--far-only DIR...] \
        [--near-own DIR...] [--own-good DIR... [--min-psc P] [--passed-within M]] --holdout DIR --out W2 [--aux [--aux-plain]] [--occupancy] \
        [--stop-below M --near-goal M --anchor K] [--before-collision K]
    python experiments/aggregated_dagger.py agreement --weights W --episodes E --teacher-w-ps 3
    python experiments/aggregated_dagger.py widen --weights W --hidden-size 256 --out W2

``agreement`` measures where a reweighted teacher's labels differ from the default one's, which
``fit --far-only`` uses to keep only the default labels the two teachers share; ``--privileged``
and ``--aux`` add Falcon's auxiliary heads (count, positions, future paths) to the fit, and
``--occupancy`` an order-free one (who is in which sector around the robot). ``--own-good``
imitates the student's own successful, spacious episodes (with ``--passed-within``, only those
that passed someone); ``--stop-below`` with ``--near-goal``
and ``--anchor`` retrains only where the student stops, keeping the rest of the policy
(``--train-only stop-logit``: exactly). ``fit --scratch`` starts a fresh network (of another
width with ``--hidden-size``) instead, and ``widen`` makes an existing one wider without changing
what it does, to test whether the 128-unit LSTM limits what the student can learn.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import math
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from safetensors.torch import load_file, save_file
from torch import nn

from huma.config import make_world_config
from huma.policies.rl import NET_CONFIGS, AuxConfig, AuxHeads, PointNavNet
from huma.rl.bc import dagger_behaviour
from huma.rl.checkpoint import load_inference, save_inference
from huma.rl.simenv import PolicyExpert, make_sim_envs
from huma.rl.train import Collector

ROLLOUT_STEPS = 128
NUM_ENVS = 16


def nearest_person(infos: list[dict]) -> np.ndarray:
    """Each env's distance to its nearest person, metres (99 with nobody there)."""
    return np.array([np.min(np.linalg.norm(i["world"].human_positions - i["world"].robot_position, axis=-1),
                            initial=99.0) for i in infos])


def collect(a: argparse.Namespace) -> None:
    """Write ``a.steps`` DAgger-labelled env steps as shards; ``human_distance`` is kept for analysis."""
    torch.set_num_threads(1)
    torch.manual_seed(a.seed)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    net = load_inference(a.weights)
    net.eval()
    weights = {"w_ps": a.teacher_w_ps, "w_prox": a.teacher_w_prox, "people": a.teacher_people,
               "memory_steps": a.teacher_memory_steps}
    overrides = {k: v for k, v in weights.items() if v is not None}
    if overrides and a.expert != "teacher":
        sys.exit("collect: --teacher-* options need --expert teacher")
    envs, expert = make_sim_envs(a.episodes, NUM_ENVS, a.seed, expert=a.expert, expert_overrides=overrides)
    col = Collector(envs, net, ROLLOUT_STEPS, torch.device("cpu"), window=200, want_privileged=a.privileged)
    col.restart(a.seed)
    gen = torch.Generator().manual_seed(a.seed)
    dagger = dagger_behaviour(expert, a.beta, gen, a.student)
    near: list[list[float]] = []  # nearest person per step and env, for the current rollout

    def behaviour(logits, obs, infos, previous):
        near.append(nearest_person(infos).tolist())
        return dagger(logits, obs, infos, previous)

    total, shard, t0 = 0, 0, time.time()
    while total < a.steps:
        near.clear()
        n = col.collect(behaviour)
        st = col.storage
        privileged = {"human_num": st.human_num[:n].contiguous(),
                      "human_future": st.human_future[:n].contiguous()} if a.privileged else {}
        save_file({
            **privileged,
            "depth": st.depth[:n].to(torch.float16).contiguous(),
            "pointgoal": st.pointgoal[:n].contiguous(),
            "prev_actions": st.prev_actions[:n].contiguous(),
            "masks": st.masks[:n].contiguous(),
            "hidden0": st.hidden0.contiguous(),
            "expert_actions": st.expert_actions[:n].contiguous(),
            "actions": st.actions[:n].contiguous(),
            "human_distance": torch.tensor(near, dtype=torch.float32),
        }, str(out / f"shard{shard:05d}.safetensors"))
        shard += 1
        total += n * NUM_ENVS
        col.next_rollout()
        agree = float((st.actions[:n] == st.expert_actions[:n]).float().mean())
        w = col.window_means()
        print(f"{total} steps {total / (time.time() - t0):.0f} sps agree {agree:.3f} "
              f"SR {w.get('success', float('nan')):.2f} eps {col.episodes}", flush=True)


def teacher_agreement(a: argparse.Namespace) -> None:
    """How often the default and a reweighted teacher pick the same action, by distance to the
    nearest person, on the states the student drives into: where they agree, the default
    teacher's stored labels can stand for the reweighted one's (``fit --far-only``)."""
    torch.set_num_threads(1)
    torch.manual_seed(a.seed)
    net = load_inference(a.weights)
    net.eval()
    envs, default = make_sim_envs(a.episodes, NUM_ENVS, a.seed, expert="teacher")
    other = PolicyExpert(envs, "teacher", w_ps=a.teacher_w_ps, w_prox=a.teacher_w_prox)
    col = Collector(envs, net, ROLLOUT_STEPS, torch.device("cpu"), window=200, want_privileged=False)
    col.restart(a.seed)
    dagger = dagger_behaviour(default, a.beta, torch.Generator().manual_seed(a.seed), "argmax")
    edges = np.array([0.0, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 99.0])
    same, count = np.zeros(len(edges) - 1), np.zeros(len(edges) - 1)

    def behaviour(logits, obs, infos, previous):
        near = nearest_person(infos)
        executed, labels = dagger(logits, obs, infos, previous)
        bins = np.digitize(near, edges[1:-1])
        np.add.at(same, bins, other(obs, infos, previous) == labels.numpy())
        np.add.at(count, bins, 1)
        return executed, labels

    while count.sum() < a.steps:
        col.collect(behaviour)
        col.next_rollout()
    for lo, hi, s_, n in zip(edges[:-1], edges[1:], same, count):
        print(f"nearest person {lo:.1f}-{hi:.1f} m: {int(n)} states, agreement {s_ / max(n, 1):.3f}")


def finished_episodes(shards: list[dict[str, torch.Tensor]]):
    """The joined collection (each key concatenated along time) and its finished episodes as
    ``(env, first step, end step)``.

    The shards of one ``collect`` run are consecutive rollouts of the same 16 envs, so they are
    joined along time and cut into episodes at ``masks == 0``; the last, unfinished episode of
    each env is left out."""
    joined = {k: torch.cat([s[k] for s in shards]) for k in ("masks", "actions", "pointgoal", "human_distance")}
    masks = joined["masks"]
    spans = [(e, a, b) for e in range(masks.shape[1])
             for a, b in itertools.pairwise([0] + torch.nonzero(masks[1:, e] == 0).flatten().add(1).tolist())]
    return joined, spans


def good_episode_steps(shards: list[dict[str, torch.Tensor]], success_distance: float,
                       min_psc: float, passed_within: float | None = None) -> list[torch.Tensor]:
    """Per shard, 1 at the steps of episodes that reached the goal while keeping personal space.

    An episode (:func:`finished_episodes`) is a success if its last action is STOP with the
    point-goal closer than ``success_distance`` (Euclidean, so at most the geodesic one), and
    its PSC is the share of its steps after the first with the nearest person at 1 m or more
    (Euclidean, so a lower bound of Falcon's geodesic PSC). With ``passed_within`` an episode
    also needs someone nearer than that at some step: most successes meet nobody on the way,
    and those say nothing about keeping space from people."""
    joined, spans = finished_episodes(shards)
    actions, goal, near = joined["actions"], joined["pointgoal"][..., 0], joined["human_distance"]
    good = torch.zeros_like(joined["masks"])
    for e, a, b in spans:
        steps = near[a + 1:b, e]
        psc = float((steps >= 1.0).float().mean()) if len(steps) else 1.0
        met = passed_within is None or (len(steps) and float(steps.min()) < passed_within)
        if actions[b - 1, e] == 0 and goal[b - 1, e] < success_distance and psc >= min_psc and met:
            good[a:b, e] = 1.0
    return list(good.split(ROLLOUT_STEPS))


def collision_precursor_steps(shards: list[dict[str, torch.Tensor]], k: int, max_steps: int,
                              near: float = 1.0) -> list[torch.Tensor]:
    """Per shard, 1 at the last ``k`` steps of every episode that ended in a human collision.

    A collision ends the episode (Falcon), so such an episode (:func:`finished_episodes`) is one
    cut short (fewer than ``max_steps`` steps) whose last action is not STOP and whose last step
    had someone within ``near`` metres (the contact distance is 0.55 m; a step moves the robot
    0.25 m and a person about 0.1 m). These are the steps where the student's own choices led
    into the person: on the α = 0.6 average's collections it agreed with the teacher on 56 % of
    them, against 76 % overall."""
    joined, spans = finished_episodes(shards)
    actions, nearest = joined["actions"], joined["human_distance"]
    marked = torch.zeros_like(joined["masks"])
    for e, a, b in spans:
        if b - a < max_steps and actions[b - 1, e] != 0 and nearest[b - 1, e] < near:
            marked[max(a, b - k):b, e] = 1.0
    return list(marked.split(ROLLOUT_STEPS))


def load_shards(dirs: list[str], far_only: float | None = None, near_own: float | None = None,
                own_good: float | None = None, passed_within: float | None = None,
                before_collision: int | None = None) -> list[dict[str, torch.Tensor]]:
    """Every full-length shard under ``dirs`` (a shorter last rollout is skipped), each with a
    per-step loss ``weight``: 1, or with ``far_only`` 1 only where the nearest person was at
    least that far (the steps whose labels another teacher would mostly share). With
    ``near_own`` every step counts, but where the nearest person was closer than that the label
    is the executed action (the collecting student's own, or the teacher's with probability β):
    the fit then fixes navigation while anchoring how the student already behaves near people.
    With ``own_good`` (a minimum PSC) the label is the executed action and only the steps of the
    successful episodes with at least that PSC count (:func:`good_episode_steps`): the student
    imitates what worked on its own states, a filtered self-imitation step."""
    seqs = []
    for d in dirs:
        files = sorted(Path(d).glob("shard*.safetensors"))
        if not files:
            sys.exit(f"{d}: no shard*.safetensors files; run 'collect' into it first")
        loaded = []
        for f in files:
            s = load_file(str(f))
            if (far_only is not None or near_own is not None or own_good is not None or before_collision is not None) \
                    and "human_distance" not in s:
                sys.exit(f"{f}: no human_distance (collected before it was recorded); "
                         "it cannot be used with --far-only, --near-own, --own-good or --before-collision")
            if near_own is not None:
                s["expert_actions"] = torch.where(s["human_distance"] >= near_own, s["expert_actions"], s["actions"])
            if s["depth"].shape[0] == ROLLOUT_STEPS:
                s["weight"] = torch.ones(s["expert_actions"].shape) if far_only is None \
                    else (s["human_distance"] >= far_only).float()
                loaded.append(s)
        if own_good is not None and loaded:
            success_distance = make_world_config().success_distance
            for s, good in zip(loaded, good_episode_steps(loaded, success_distance, own_good, passed_within)):
                s["expert_actions"], s["weight"] = s["actions"], good
        if before_collision is not None and loaded:
            for s, marked in zip(loaded, collision_precursor_steps(loaded, before_collision,
                                                                   make_world_config().max_steps)):
                s["weight"] = s["weight"] * marked
        seqs += loaded
    return seqs


def stop_with_margin(shard: dict[str, torch.Tensor], stop_below: float) -> torch.Tensor:
    """The labels with every STOP at a point-goal of ``stop_below`` metres or more replaced by a
    move towards the goal: FORWARD if it is within 30° of the heading, else a turn towards it.

    The teacher stops as soon as the geodesic distance is at most 0.2 m, and Falcon counts a
    success only below 0.2 m, so a tenth of its STOP labels sit within 2 cm of the edge (r of
    0.18–0.20 m). A student that reads r from its sensor with any slack then stops just outside:
    all 13 wrong STOPs of the α = 0.6 average on val ended 0.20–0.30 m from the goal. One more
    step from there lands within ~0.15 m (a FORWARD is 0.25 m), so the relabelled student keeps
    a margin inside the success radius."""
    labels = shard["expert_actions"].clone()
    r, theta = shard["pointgoal"][..., 0], shard["pointgoal"][..., 1]
    late = (labels == 0) & (r >= stop_below)
    move = torch.where(theta.abs() < math.radians(30), 1, torch.where(theta > 0, 2, 3))
    labels[late] = move[late]
    return labels


def batch(shards: list[dict[str, torch.Tensor]], idx: list[tuple[int, int]]):
    """Sequences ``(shard, env)`` stacked and flattened time-major, as ``forward_sequence`` takes them."""
    def cat(key):
        return torch.stack([shards[s][key][:, e] for s, e in idx], dim=1)  # (T, B, ...)

    depth = cat("depth").float()
    t, b = depth.shape[:2]

    def flat(x):
        return x.reshape(t * b, *x.shape[2:])

    hidden0 = torch.stack([shards[s]["hidden0"][e] for s, e in idx])
    return flat(depth), flat(cat("pointgoal")), flat(cat("prev_actions")), flat(cat("masks")), hidden0, \
        flat(cat("expert_actions")), flat(cat("weight"))


def aux_batch(shards: list[dict[str, torch.Tensor]], idx: list[tuple[int, int]]):
    """(rows, human_num, human_future) of the sequences in ``idx`` collected with --privileged:
    ``rows`` indexes them in :func:`batch`'s time-major flattening; None if there are none."""
    with_targets = [b for b, (s, _) in enumerate(idx) if "human_future" in shards[s]]
    if not with_targets:
        return None
    t = shards[idx[0][0]]["depth"].shape[0]
    rows = torch.tensor([step * len(idx) + b for step in range(t) for b in with_targets])
    num = torch.stack([shards[idx[b][0]]["human_num"][:, idx[b][1]] for b in with_targets], dim=1).reshape(-1)
    future = torch.stack([shards[idx[b][0]]["human_future"][:, idx[b][1]] for b in with_targets], dim=1)
    return rows, num, future.reshape(-1, *future.shape[2:])


OCCUPANCY_SECTORS = 8
OCCUPANCY_RINGS = (1.0, 2.0, 3.5)  # metres: the ring edges around the robot


def occupancy_target(human_future: torch.Tensor) -> torch.Tensor:
    """Which of 8 sectors × 3 rings around the robot (all 360°, not only the camera's 90°) hold
    a person now, from the robot-frame path sensor (N, 6, 5, 2): a target that does not depend
    on the order the simulator lists people in, unlike the position head's, and that asks the
    LSTM to remember people who have left the view (those who walk into the robot's side)."""
    pos = human_future[:, :, 0, :]
    valid = pos[..., 0] > -50.0  # the sensor pads missing people with -100
    sector = ((torch.atan2(pos[..., 1], pos[..., 0]) + math.pi) / (2 * math.pi / OCCUPANCY_SECTORS)).long()
    ring = torch.bucketize(pos.norm(dim=-1), torch.tensor(OCCUPANCY_RINGS))
    keep = valid & (ring < len(OCCUPANCY_RINGS))
    cells = torch.zeros(pos.shape[0], len(OCCUPANCY_RINGS) * OCCUPANCY_SECTORS)
    rows = torch.arange(pos.shape[0]).unsqueeze(-1).expand_as(ring)
    cells[rows[keep], (ring * OCCUPANCY_SECTORS + sector.clamp(max=OCCUPANCY_SECTORS - 1))[keep]] = 1.0
    return cells


def start_state(net, stored: torch.Tensor, zero_start: bool) -> torch.Tensor:
    """The LSTM state each sequence starts from: the collecting policy's, or zeros for a network of
    another lineage (``fit --scratch`` or ``--zero-start``), for which the collecting policy's state
    means nothing; it then reads each 128-step sequence without its past.
    A network widened from the collecting one (``widen``) gets the stored state with its new units
    at zero; their outgoing weights start at zero, so this is the state the narrow one had."""
    if zero_start:
        return net.initial_hidden(stored.shape[0])
    extra = net.cfg.hidden_size - stored.shape[-1]
    return F.pad(stored, (0, extra)) if extra > 0 else stored


@torch.no_grad()
def widen_lstm(net: PointNavNet, hidden_size: int, seed: int) -> PointNavNet:
    """The same policy with a wider LSTM (Net2WiderNet with zero outgoing weights, Chen et al. 2016).

    Each new unit gets the input weights a fresh LSTM of the new width would draw, and every
    weight reading a new unit (the recurrent ones, the second layer's input ones, the actor's
    and the critic's) starts at zero, so the widened network computes exactly what the narrow one
    did, and training can then use the new units. Gates are stacked (i, f, g, o) in blocks of H."""
    old_h = net.cfg.hidden_size
    if hidden_size <= old_h:
        sys.exit(f"widen: --hidden-size must exceed the network's {old_h}")
    cfg = dataclasses.replace(net.cfg, hidden_size=hidden_size, name=f"{net.cfg.name}-h{hidden_size}")
    torch.manual_seed(seed)
    wide = PointNavNet(cfg)
    narrow_state, wide_state = net.state_dict(), wide.state_dict()
    for name, w in wide_state.items():
        old = narrow_state[name]
        if name.startswith("rnn."):
            gates_new, gates_old = w.view(4, hidden_size, *w.shape[1:]), old.view(4, old_h, *old.shape[1:])
            if name.startswith(("rnn.weight_hh", "rnn.weight_ih_l1")):
                gates_new[:, :, old_h:] = 0.0  # nothing reads a new unit yet
                gates_new[:, :old_h, :old_h] = gates_old
            else:
                gates_new[:, :old_h, ...] = gates_old
        elif name.startswith(("actor.weight", "critic.weight")):
            w.zero_()
            w[:, :old_h] = old
        else:
            w.copy_(old)
    wide.load_state_dict(wide_state)
    return wide.eval()


@torch.no_grad()
def widen(a: argparse.Namespace) -> None:
    """Write the widened network, after checking it acts exactly as the narrow one on random inputs."""
    net = load_inference(a.weights)
    wide = widen_lstm(net, a.hidden_size, a.seed)
    g = torch.Generator().manual_seed(a.seed)
    t, n = 20, 4
    size = net.cfg.encoder_input
    depth = torch.rand(t * n, size, size, 1, generator=g)
    goal = torch.rand(t * n, 2, generator=g) * torch.tensor([5.0, 3.0])
    prev = torch.randint(0, 4, (t * n,), generator=g)
    masks = torch.ones(t * n)
    h0 = torch.randn(n, 2 * net.cfg.rnn_layers, net.cfg.hidden_size, generator=g) * 0.1
    narrow_out = net.forward_sequence(depth, goal, prev, masks, h0)
    wide_out = wide.forward_sequence(depth, goal, prev, masks, start_state(wide, h0, False))
    gap = float((narrow_out.logits - wide_out.logits).abs().max())
    if gap > 1e-5:
        sys.exit(f"widen: the widened network's logits differ by {gap:.2e}; not written")
    save_inference(a.out, wide, {"recipe": f"experiments/aggregated_dagger.py widen --hidden-size {a.hidden_size}",
                                 "widened_from": str(a.weights)})
    print(f"{a.out}: LSTM {net.cfg.hidden_size} -> {a.hidden_size}, "
          f"{sum(q.numel() for q in wide.parameters())} parameters, logits differ by at most {gap:.1e}")


@torch.no_grad()
def holdout_accuracy(net, shards, zero_start: bool = False) -> dict[str, float]:
    """Argmax agreement with the labels, overall and with the goal within 30° of the heading."""
    if not shards:
        return {}
    net.eval()
    hit = n = ahead_hit = ahead_n = 0
    for s in range(0, len(shards), 4):
        idx = [(k, e) for k in range(s, min(s + 4, len(shards))) for e in range(NUM_ENVS)]
        depth, goal, prev, masks, h0, labels, _ = batch(shards, idx)
        h0 = start_state(net, h0, zero_start)
        ok = net.forward_sequence(depth, goal, prev, masks, h0).logits.argmax(-1) == labels
        hit += int(ok.sum())
        n += len(ok)
        ahead = goal[:, 1].abs() < math.radians(30)
        ahead_hit += int(ok[ahead].sum())
        ahead_n += int(ahead.sum())
    net.train()
    return {"acc": hit / n, "acc_ahead": ahead_hit / max(1, ahead_n)}


def weighted_mean(x: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """Mean of ``x`` over the steps whose loss counts (``load_shards``' weights)."""
    return (x * weight).sum() / weight.sum().clamp(min=1.0)


def fit(a: argparse.Namespace) -> None:
    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    if not (a.data or a.far_only or a.near_own or a.own_good):
        sys.exit("fit: no shards to train on; give --data, --far-only, --near-own and/or --own-good DIR...")
    if a.passed_within is not None and not a.own_good:
        sys.exit("fit: --passed-within filters the --own-good episodes; give --own-good DIR...")
    train = load_shards(a.data, before_collision=a.before_collision) + (load_shards(a.far_only, a.far_distance) if a.far_only else []) \
        + (load_shards(a.near_own, near_own=a.far_distance) if a.near_own else []) \
        + (load_shards(a.own_good, own_good=a.min_psc, passed_within=a.passed_within) if a.own_good else [])
    if a.stop_below is not None:
        for s in train:
            s["expert_actions"] = stop_with_margin(s, a.stop_below)
    if a.near_goal is not None:
        for s in train:
            s["weight"] = s["weight"] * (s["pointgoal"][..., 0] < a.near_goal).float()
    if a.near_people is not None:
        for s in train:
            if "human_distance" not in s:
                sys.exit("--near-people needs shards collected with human_distance recorded")
            s["weight"] = s["weight"] * (s["human_distance"] < a.near_people).float()
    hold = load_shards(a.holdout)
    weighted = sum(float(s["weight"].sum()) for s in train)
    print(f"train {len(train)} shards ({len(train) * NUM_ENVS * ROLLOUT_STEPS} samples, {weighted:.0f} with loss), "
          f"holdout {len(hold)} shards", flush=True)
    if (a.init is None) == (a.scratch is None):
        sys.exit("fit: give exactly one of --init WEIGHTS and --scratch CONFIG")
    if a.scratch is not None and a.anchor:
        sys.exit("fit: --anchor needs --init (a policy to stay near)")
    if a.scratch is not None:
        overrides = {k: v for k, v in (("hidden_size", a.hidden_size), ("base_planes", a.base_planes)) if v}
        cfg = dataclasses.replace(NET_CONFIGS[a.scratch], **overrides)
        if overrides:  # e.g. small-h256: a name that says which preset it departs from, and how
            tags = {"hidden_size": "h", "base_planes": "p"}
            cfg = dataclasses.replace(cfg, name=f"{a.scratch}-" + "-".join(f"{tags[k]}{v}" for k, v in overrides.items()))
        net = PointNavNet(cfg)
        print(f"from scratch: {cfg.name}, {sum(q.numel() for q in net.parameters())} parameters", flush=True)
    else:
        net = load_inference(a.init)
    anchor = load_inference(a.init).eval() if a.anchor else None
    zero_start = a.scratch is not None or a.zero_start
    if zero_start:  # the stored states go unused, and may be of several widths: keep only their shape
        for s in train + hold:
            s["hidden0"] = s["hidden0"][..., :0]
    aux = AuxHeads(net.cfg.hidden_size, AuxConfig(weight=a.aux_weight)) if a.aux else None
    occupancy = nn.Sequential(nn.Linear(net.cfg.hidden_size, 128), nn.ReLU(),
                              nn.Linear(128, len(OCCUPANCY_RINGS) * OCCUPANCY_SECTORS)) if a.occupancy else None
    params = list(net.parameters()) + [p for m in (aux, occupancy) if m is not None for p in m.parameters()]
    if a.train_only != "all":  # the LSTM trunk, and so its features along every stored sequence, stays as it is
        for q in params:
            q.requires_grad_(False)
        params = [net.actor.weight, net.actor.bias]
        for q in params:
            q.requires_grad_(True)
            if a.train_only == "stop-logit":  # every trajectory is unchanged up to a STOP decision that changes
                q.register_hook(lambda grad: torch.cat([grad[:1], torch.zeros_like(grad[1:])]))
    opt = torch.optim.Adam(params, lr=a.lr, eps=1e-5)
    print("epoch 0", holdout_accuracy(net, hold, zero_start), flush=True)
    all_idx = [(s, e) for s in range(len(train)) for e in range(NUM_ENVS)]
    if a.own_good or a.near_goal is not None or a.near_people is not None or a.before_collision is not None:
        # most sequences carry no loss; skipped only then, so earlier fits reproduce
        all_idx = [(s, e) for s, e in all_idx if float(train[s]["weight"][:, e].sum()) > 0]
    steps_per_epoch = len(all_idx) // a.batch_seqs
    total = int(a.epochs * steps_per_epoch)
    g = torch.Generator().manual_seed(a.seed)
    t0, step = time.time(), 0
    run_loss = run_acc = 0.0
    run_aux: dict[str, float] = {}
    aux_steps = 0
    while step < total:
        perm = torch.randperm(len(all_idx), generator=g).tolist()
        for i in range(0, len(perm) - a.batch_seqs + 1, a.batch_seqs):
            if step >= total:
                break
            idx = [all_idx[j] for j in perm[i:i + a.batch_seqs]]
            depth, goal, prev, masks, h0, labels, weight = batch(train, idx)
            h0 = start_state(net, h0, zero_start)
            out = net.forward_sequence(depth, goal, prev, masks, h0)
            loss = weighted_mean(F.cross_entropy(out.logits, labels, reduction="none"), weight)
            if anchor is not None:  # elsewhere, stay the policy we started from: KL(π_init ‖ π)
                with torch.no_grad():
                    init_logp = F.log_softmax(anchor.forward_sequence(depth, goal, prev, masks, h0).logits, -1)
                kl = (init_logp.exp() * (init_logp - F.log_softmax(out.logits, -1))).sum(-1)
                loss = loss + a.anchor * weighted_mean(kl, 1.0 - weight)
            targets = aux_batch(train, idx) if aux is not None or occupancy is not None else None
            if targets is not None:
                rows, num, future = targets
                raw = aux.losses(out.features[rows], num, future) if aux is not None else {}
                if occupancy is not None:
                    raw["occupancy"] = F.binary_cross_entropy_with_logits(occupancy(out.features[rows]),
                                                                          occupancy_target(future))
                loss = loss + (a.aux_weight * sum(raw.values()) if a.aux_plain or aux is None else aux.total(raw))
                run_aux = {k: run_aux.get(k, 0.0) + float(v.detach()) for k, v in raw.items()}
                aux_steps += 1
            opt.zero_grad(set_to_none=False)
            loss.backward()
            nn.utils.clip_grad_norm_(params, 2.0)
            opt.step()
            run_loss += float(loss.detach())
            run_acc += float(weighted_mean((out.logits.argmax(-1) == labels).float(), weight))
            step += 1
            if step % 50 == 0:
                print(f"step {step}/{total} loss {run_loss / 50:.3f} acc {run_acc / 50:.3f} "
                      f"{step * a.batch_seqs * ROLLOUT_STEPS / (time.time() - t0):.0f} samples/s"
                      + "".join(f" aux_{k} {v / aux_steps:.3f}" for k, v in run_aux.items()), flush=True)
                run_loss = run_acc = 0.0
                run_aux, aux_steps = {}, 0
            if step % steps_per_epoch == 0 or step == total:
                print(f"epoch {step / steps_per_epoch:.2f}", holdout_accuracy(net, hold, zero_start), flush=True)
                save_inference(a.out, net, {"recipe": "experiments/aggregated_dagger.py fit"})


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser("collect", help="label the student's own states with the teacher, into shards")
    c.add_argument("--weights", required=True, help="the student (inference .safetensors)")
    c.add_argument("--episodes", required=True, help="episode set name or file")
    c.add_argument("--out", required=True, help="shard directory")
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--beta", type=float, default=0.2, help="probability of executing the expert's action")
    c.add_argument("--expert", choices=("teacher", "astar"), default="teacher",
                   help="the labeller (astar: the shortest path, blind to people, and the cheap one "
                        "when the labels go unused, as with fit --own-good)")
    c.add_argument("--student", default="argmax", choices=("argmax", "sample"))
    c.add_argument("--steps", type=int, default=300_000)
    c.add_argument("--teacher-w-ps", type=float, default=None, help="the labelling teacher's personal-space weight")
    c.add_argument("--teacher-w-prox", type=float, default=None, help="the labelling teacher's proximity weight")
    c.add_argument("--teacher-people", choices=("all", "seen"), default=None,
                   help="'seen': the labelling teacher knows only the people the camera has shown")
    c.add_argument("--teacher-memory-steps", type=int, default=None, help="how long 'seen' remembers a person")
    c.add_argument("--privileged", action="store_true",
                   help="also store the people's count and future paths, the auxiliary heads' targets")
    c.set_defaults(func=collect)
    g = sub.add_parser("agreement", help="default vs reweighted teacher labels, by distance to the nearest person")
    g.add_argument("--weights", required=True, help="the student that drives (inference .safetensors)")
    g.add_argument("--episodes", required=True, help="episode set name or file")
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--beta", type=float, default=0.2, help="probability of executing the default teacher's action")
    g.add_argument("--steps", type=int, default=20_000)
    g.add_argument("--teacher-w-ps", type=float, default=3.0)
    g.add_argument("--teacher-w-prox", type=float, default=0.5)
    g.set_defaults(func=teacher_agreement)
    w = sub.add_parser("widen", help="the same policy with a wider LSTM, to fit further")
    w.add_argument("--weights", required=True, help="inference .safetensors to widen")
    w.add_argument("--hidden-size", type=int, required=True)
    w.add_argument("--out", required=True)
    w.add_argument("--seed", type=int, default=0)
    w.set_defaults(func=widen)
    f = sub.add_parser("fit", help="train on every shard collected so far")
    f.add_argument("--init", default=None, help="starting weights (inference .safetensors)")
    f.add_argument("--scratch", choices=sorted(NET_CONFIGS), default=None,
                   help="instead of --init: a fresh network of this preset (sequences start from a zero LSTM state)")
    f.add_argument("--hidden-size", type=int, default=None, help="with --scratch: the LSTM width")
    f.add_argument("--zero-start", action="store_true",
                   help="start every sequence from a zero LSTM state (for a student of another lineage than the collectors)")
    f.add_argument("--base-planes", type=int, default=None, help="with --scratch: the ResNet's base planes")
    f.add_argument("--data", nargs="*", default=[], help="shard directories to train on (every step's label counts)")
    f.add_argument("--far-only", nargs="*", default=[],
                   help="shard directories whose labels count only where the nearest person is --far-distance or more")
    f.add_argument("--near-own", nargs="*", default=[],
                   help="shard directories labelled by the teacher beyond --far-distance and by the executed "
                        "action nearer (keeps the collecting student's behaviour near people)")
    f.add_argument("--own-good", nargs="*", default=[],
                   help="shard directories whose successful episodes with PSC >= --min-psc are imitated "
                        "(executed actions); every other step is left out")
    f.add_argument("--min-psc", type=float, default=0.95, help="fraction of steps with everyone 1 m away or more")
    f.add_argument("--passed-within", type=float, default=None, metavar="M",
                   help="with --own-good: keep only the episodes in which someone came nearer than M metres")
    f.add_argument("--far-distance", type=float, default=2.5, help="metres; see 'agreement'")
    f.add_argument("--stop-below", type=float, default=None,
                   help="metres: relabel the teacher's STOPs at this point-goal distance or more as a move "
                        "towards the goal (a margin inside Falcon's 0.2 m success radius)")
    f.add_argument("--near-goal", type=float, default=None,
                   help="metres: count the loss only where the point-goal is closer than this")
    f.add_argument("--near-people", type=float, default=None,
                   help="metres: count the loss only where the nearest person is closer than this")
    f.add_argument("--before-collision", type=int, default=None, metavar="K",
                   help="count the loss of the --data shards only on the last K steps of the episodes "
                        "that ended in a human collision")
    f.add_argument("--anchor", type=float, default=None,
                   help="weight of KL(π_init ‖ π) on the steps whose label does not count: a targeted fix "
                        "that leaves the rest of the policy where it was")
    f.add_argument("--train-only", choices=("all", "actor", "stop-logit"), default="all",
                   help="'actor': only the actor head; 'stop-logit': only its STOP row (weights and bias), "
                        "a surgical change to when the policy stops")
    f.add_argument("--aux", action="store_true",
                   help="train Falcon's auxiliary heads (Falcon's weighting) on the shards collected with --privileged")
    f.add_argument("--aux-weight", type=float, default=AuxConfig.weight, help="each head's weight · sigmoid(loss)")
    f.add_argument("--aux-plain", action="store_true",
                   help="weight · loss instead: the position losses (several m²) saturate the sigmoid")
    f.add_argument("--occupancy", action="store_true",
                   help="also predict which sectors and rings around the robot hold a person (BCE, "
                        "weighted by --aux-weight), on the shards collected with --privileged")
    f.add_argument("--holdout", nargs="*", default=[], help="shard directories to measure agreement on")
    f.add_argument("--out", required=True, help="output weights, rewritten after every epoch")
    f.add_argument("--epochs", type=float, default=3)
    f.add_argument("--lr", type=float, default=5e-4)
    f.add_argument("--batch-seqs", type=int, default=16, help="128-step sequences per minibatch")
    f.add_argument("--threads", type=int, default=2)
    f.add_argument("--seed", type=int, default=0)
    f.set_defaults(func=fit)
    a = p.parse_args()
    a.func(a)


if __name__ == "__main__":
    main()
