"""``huma train rl``, ``huma train bc`` and ``huma rl {params,export,plot,soup}``.

The same command runs on one process or under ``torchrun`` (DD-PPO)::

    huma train rl --config small --run-dir runs/small --bc-warmstart 300000
    torchrun --nproc_per_node 2 -m huma.cli train rl --run-dir runs/ddp
    huma train rl --run-dir runs/small --resume

Wiring: ``register(subparsers)`` adds the top-level ``train`` (with ``rl`` and ``bc`` under it) and
``rl`` commands. ``torchrun -m huma.cli`` runs the whole ``huma`` command on each rank.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import fields
from pathlib import Path

import torch

from huma.sim.config import RewardConfig, parse_field_overrides
from huma.errors import HumaError
from huma.rl.net import AuxConfig, NET_CONFIGS, parameter_table
from huma.rl.bc import STUDENT_ACTIONS, BCConfig
from huma.rl.ppo import PPOConfig
from huma.rl.train import TrainConfig, Trainer, with_overrides

_PPO_FLAGS = {f.name: f.type for f in fields(PPOConfig) if f.type in ("int", "float")}
_BC_FLAGS = {f.name: f.type for f in fields(BCConfig) if f.type in ("int", "float")}


def default_device() -> str:
    return "cuda" if torch.cuda.is_available() else "cpu"


def _add_common(p: argparse.ArgumentParser, algorithm: str) -> None:
    p.add_argument("--config", choices=sorted(NET_CONFIGS), default="small", help="network preset")
    p.add_argument("--hidden-size", type=int, default=None,
                   help="LSTM units, overriding the preset's (small: 128, falcon: 512)")
    p.add_argument("--run-dir", type=Path, required=True, help="where checkpoints and logs go")
    p.add_argument("--resume", action="store_true", help="continue from the newest checkpoint in --run-dir")
    p.add_argument("--env", choices=("sim", "toy"), default="sim",
                   help="'sim': huma's simulator; 'toy': a trivial point-goal env for smoke tests")
    p.add_argument("--episodes", default="train", help="episode set name or file for --env sim")
    p.add_argument("--crowd", default="falcon", help="crowd preset for --env sim")
    p.add_argument("--humans", type=int, default=None,
                   help="override every episode's human count for --env sim (0: navigation only)")
    p.add_argument("--step-preset", default="classic", help="step-size preset for --env sim (classic|falcon)")
    p.add_argument("--human-collision-penalty", type=float, default=RewardConfig.human_collision,
                   help="social reward's charge for a human collision (default: Falcon's 0.015)")
    p.add_argument("--reward", action="append", default=[], metavar="FIELD=VALUE",
                   help="set another RewardConfig field of the social reward, e.g. proximity=0.05 "
                        "(repeatable; default: Falcon's values)")
    p.add_argument("--num-envs", type=int, default=16, help="envs per process")
    p.add_argument("--total-steps", type=int, default=TrainConfig.total_steps, help="env steps over all processes")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--checkpoint-interval", type=int, default=TrainConfig.checkpoint_interval, help="updates")
    p.add_argument("--device", default=default_device(), help="cpu or cuda[:i] (default: cuda when available)")
    p.add_argument("--threads", type=int, default=0, help="torch CPU threads (0: torch's default)")
    p.add_argument("--no-aux", action="append", default=[], choices=("count", "position", "trajectory", "all"),
                   help="switch an auxiliary head off (repeatable)")
    p.add_argument("--init-from", default=None, help="warm-start weights (.safetensors)")
    p.add_argument("--reset-critic", action="store_true", help="re-initialise the critic after --init-from")
    p.add_argument("--sync-frac", type=float, default=TrainConfig.sync_frac, help="DD-PPO straggler threshold")
    p.add_argument("--no-progress", action="store_true", help="no tqdm bar")
    for name, typ in _PPO_FLAGS.items():
        p.add_argument(f"--{name.replace('_', '-')}", dest=f"ppo_{name}", type=int if typ == "int" else float,
                       default=None, help=f"PPO {name} (default {getattr(PPOConfig, name)})")
    for name, typ in _BC_FLAGS.items():
        p.add_argument(f"--bc-{name.replace('_', '-')}", dest=f"bc_{name}", type=int if typ == "int" else float,
                       default=None, help=f"BC {name} (default {getattr(BCConfig, name)})")
    p.add_argument("--expert", choices=("teacher", "explorer", "astar", "route"), default="teacher",
                   help="the privileged expert of BC and of PPO with --kickstart-coef")
    p.add_argument("--near-expert", choices=("teacher", "explorer", "astar", "route"), default=None,
                   help="a second expert for the states with a person within --near-radius m (e.g. --expert route "
                        "--near-expert teacher: the route policy's recipe, docs/rl.md)")
    p.add_argument("--near-radius", type=float, default=3.0, help="metres, for --near-expert (default 3)")
    p.add_argument("--teacher", action="append", default=[], metavar="FIELD=VALUE",
                   help="teacher/explorer expert: set a TeacherConfig field, e.g. w_ps=3 (repeatable; "
                        "the expert always acts in the RL policy's four actions)")
    p.add_argument("--dagger", action="store_true", help="DAgger relabelling during BC")
    p.add_argument("--bc-student", dest="bc_student_action", choices=STUDENT_ACTIONS, default=None,
                   help="the student's executed action under DAgger: a softmax sample (default) or the argmax")
    p.set_defaults(algorithm=algorithm)


def _register_train(train_subparsers) -> None:
    """Add ``rl`` and ``bc`` under ``huma train``."""
    rl = train_subparsers.add_parser("rl", help="train the RL policy with PPO / DD-PPO")
    _add_common(rl, "ppo")
    rl.add_argument("--bc-warmstart", dest="warmstart_steps", type=int, default=0, metavar="STEPS",
                    help="first clone the expert for STEPS env steps (into RUN_DIR/bc), then PPO from it")
    rl.set_defaults(func=run_train)
    bc = train_subparsers.add_parser("bc", help="behaviour cloning (optionally DAgger) from a privileged expert")
    _add_common(bc, "bc")
    bc.set_defaults(func=run_train, warmstart_steps=0)


def register(subparsers) -> None:
    """Add ``huma train rl|bc`` and ``huma rl params|export|plot|soup``."""
    train = subparsers.add_parser("train", help="train policies: huma train rl | huma train bc")
    _register_train(train.add_subparsers(dest="train_command", required=True))
    rl = subparsers.add_parser("rl", help="RL policy utilities")
    sub = rl.add_subparsers(dest="rl_command", required=True)
    params = sub.add_parser("params", help="print parameter counts of the network presets")
    params.set_defaults(func=run_params)
    export = sub.add_parser("export", help="write inference weights (no aux heads) from a training checkpoint")
    export.add_argument("checkpoint", type=Path, help="a ckpt.*.safetensors file or a run directory")
    export.add_argument("output", type=Path)
    export.set_defaults(func=run_export)
    plot = sub.add_parser("plot", help="learning-curve PNG of a training run (BC phase + PPO)")
    plot.add_argument("run_dir", type=Path)
    plot.add_argument("output", type=Path)
    plot.set_defaults(func=run_plot)
    soup = sub.add_parser("soup", help="average the weights of checkpoints fine-tuned from one another (WiSE-FT)")
    soup.add_argument("checkpoints", type=Path, nargs="+", help="two or more inference checkpoints of one lineage")
    soup.add_argument("--coefficients", type=float, nargs="+", default=None,
                      help="one weight per checkpoint, scaled to sum to 1 (default: uniform)")
    soup.add_argument("--out", type=Path, required=True, help="the averaged inference checkpoint to write")
    soup.set_defaults(func=run_soup)


# --------------------------------------------------------------------------------------------
# Handlers
# --------------------------------------------------------------------------------------------


def run_params(args: argparse.Namespace) -> int:
    print(f"{'config':8} {'policy':>12} {'encoder':>12} {'aux heads':>12}")
    for name, total, enc, aux in parameter_table():
        print(f"{name:8} {total:12,d} {enc:12,d} {aux:12,d}")
    return 0


def run_export(args: argparse.Namespace) -> int:
    from huma.rl import checkpoint as ckpt

    path = args.checkpoint
    if path.is_dir():
        path = ckpt.latest_checkpoint(path) or path / "final.safetensors"
    net = ckpt.load_inference(path)
    extra = {"source": str(path)}
    if path.with_suffix(".json").is_file():  # a training checkpoint: keep its recipe and counters
        doc = json.loads(path.with_suffix(".json").read_text())
        extra.update(train_config=doc["hyperparameters"], counters=doc["counters"])
    out = ckpt.save_inference(args.output, net, extra=extra)
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB)")
    return 0


def run_plot(args: argparse.Namespace) -> int:
    from huma.rl.curves import plot_run

    print(f"wrote {plot_run(args.run_dir, args.output)}")
    return 0


def run_soup(args: argparse.Namespace) -> int:
    from huma.rl.soup import soup_file

    out, weights = soup_file(args.checkpoints, args.out, args.coefficients)
    mix = ", ".join(f"{c:.3f} × {p}" for p, c in zip(args.checkpoints, weights))
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB): {mix}")
    return 0


def config_from_args(args: argparse.Namespace, algorithm: str) -> TrainConfig:
    off = set(args.no_aux)
    aux = AuxConfig(count="count" not in off and "all" not in off,
                    position="position" not in off and "all" not in off,
                    trajectory="trajectory" not in off and "all" not in off)
    overrides = {k: v for k, v in vars(args).items() if k.startswith(("ppo_", "bc_")) and v is not None}
    episodes = "toy" if args.env == "toy" else args.episodes
    cfg = TrainConfig(algorithm=algorithm, net=args.config, hidden_size=args.hidden_size, episodes=episodes, crowd=args.crowd,
                      humans=args.humans, step_preset=args.step_preset,
                      human_collision_penalty=args.human_collision_penalty,
                      reward=parse_field_overrides(args.reward, RewardConfig, "--reward", "proximity=0.05",
                                                   reserved={"human_collision": "--human-collision-penalty"}),
                      num_envs=args.num_envs, total_steps=args.total_steps,
                      seed=args.seed, checkpoint_interval=args.checkpoint_interval, sync_frac=args.sync_frac,
                      init_from=args.init_from, reset_critic=args.reset_critic, aux=aux)
    cfg = with_overrides(cfg, **overrides)
    if args.dagger:
        cfg = with_overrides(cfg, bc_dagger=True)
    return with_overrides(cfg, teacher=expert_overrides(args.teacher, args.expert if cfg.needs_expert else None))


def expert_overrides(pairs: list[str], expert: str | None) -> dict:
    """``--teacher FIELD=VALUE`` pairs, for the run's expert (None: the run has none)."""
    if not pairs:
        return {}
    from huma.policies import policy_entry

    if expert is None or not policy_entry(expert).teacher_config:
        raise HumaError(f"--teacher applies to an --expert teacher or explorer, not {expert!r}")
    from huma.policies.teacher import parse_teacher_overrides

    overrides = parse_teacher_overrides(pairs)
    if overrides.get("actions", "rl") != "rl":
        raise HumaError(f"--teacher actions={overrides['actions']}: a training expert labels in the RL "
                        "policy's four actions (actions=rl)")
    return overrides


def make_envs(args: argparse.Namespace, cfg: TrainConfig, rank: int):
    """The training envs of one process, and the expert for BC or kickstarted PPO (else None)."""
    route = NET_CONFIGS[cfg.net].goal_sensor == "route"
    if args.env == "toy":
        from huma.rl.toyenv import ToyGoalEnv, toy_expert

        if route:
            raise HumaError(f"--config {cfg.net} follows a route; the toy env has none (use --env sim)")

        envs = ToyGoalEnv(cfg.num_envs, NET_CONFIGS[cfg.net].encoder_input, seed=cfg.seed + rank)
        return envs, (lambda obs, infos, previous: toy_expert(obs, infos))
    from huma.rl.simenv import make_sim_envs

    return make_sim_envs(args.episodes, cfg.num_envs, seed=cfg.seed + 1000 * rank, crowd=args.crowd,
                         step_preset=args.step_preset, expert=args.expert if cfg.needs_expert else None,
                         humans=cfg.humans, human_collision_penalty=cfg.human_collision_penalty,
                         reward_overrides=cfg.reward, expert_overrides=cfg.teacher,
                         route="known" if route else "none",
                         near_expert=args.near_expert if cfg.needs_expert else None, near_radius=args.near_radius)


def run_train(args: argparse.Namespace) -> int:
    from huma.rl.ddppo import init_distributed, shutdown

    if args.threads:
        torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise HumaError(f"--device {args.device}: CUDA is not available on this machine")
    ctx = init_distributed(device)
    if device.type == "cuda" and ctx.distributed:
        device = torch.device("cuda", ctx.local_rank)
    try:
        run_dir = args.run_dir
        init_from = args.init_from
        if args.algorithm == "ppo" and args.warmstart_steps:
            bc_args = argparse.Namespace(**{**vars(args), "total_steps": args.warmstart_steps,
                                            "run_dir": run_dir / "bc", "init_from": None})
            _train_once(bc_args, "bc", ctx, device)
            from huma.rl.checkpoint import latest_checkpoint

            init_from = str(latest_checkpoint(run_dir / "bc"))
        ppo_args = argparse.Namespace(**{**vars(args), "init_from": init_from})
        out = _train_once(ppo_args, args.algorithm, ctx, device)
        if ctx.is_main and out is not None:
            print(f"inference weights: {out}")
    finally:
        shutdown(ctx)
    return 0


def _train_once(args: argparse.Namespace, algorithm: str, ctx, device: torch.device):
    cfg = config_from_args(args, algorithm)
    envs, expert = make_envs(args, cfg, ctx.rank)
    resume = args.resume or (algorithm == "bc" and args.warmstart_steps and _has_checkpoint(args.run_dir))
    trainer = Trainer(cfg, envs, args.run_dir, device=device, ctx=ctx, resume=resume,
                      progress=not args.no_progress, expert=expert)
    return trainer.run()


def _has_checkpoint(run_dir: Path) -> bool:
    from huma.rl.checkpoint import latest_checkpoint

    return latest_checkpoint(run_dir) is not None

