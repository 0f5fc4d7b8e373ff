"""The ``huma`` command: the parser, the shared world and policy flags, and ``eval``/``compare``/``render``/``demo``/``episodes``.

Every user-facing error is one line on stderr and exit status 2 (no traceback); ``--debug``
shows the traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from huma.errors import HumaError

COMMAND_GROUPS = {
    "huma.cli.train": ("train", "rl"),
    "huma.cli.vlm": ("vlm",),
    "huma.cli.ros": ("ros",),
    "huma.cli.bench": ("bench",),
    "huma.cli.layouts": ("layouts",),
    "huma.cli.pedestrians": ("pedestrians",),
}
"""Command groups in their own modules: module path -> the top-level commands its
``register(subparsers)`` adds. ``huma CMD`` imports only CMD's group, so ``huma eval --policy astar``
starts without torch; ``huma --help`` imports them all (tests/cli/test_command_groups.py checks
the names)."""


def add_world_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("world")
    g.add_argument("--crowd", choices=("falcon", "orca", "replay", "static"), default=None,
                   help="crowd model (default: the crowd preset's)")
    g.add_argument("--crowd-preset", choices=("falcon", "realistic"), default="falcon",
                   help="falcon: Falcon's human/robot speed ratio; realistic: 0.8-1.4 m/s ORCA people")
    g.add_argument("--step-preset", choices=("classic", "falcon"), default="classic",
                   help="classic: 0.25 m / 10 deg; falcon: 0.208 m / 4.77 deg (see docs/simulator.md)")
    g.add_argument("--humans", type=int, default=None, help="keep at most K people per episode")
    g.add_argument("--max-steps", type=int, default=500)
    g.add_argument("--no-stop-end", action="store_true", help="STOP away from the goal does not end the episode")
    g.add_argument("--collision", choices=("slide", "block"), default="slide")
    g.add_argument("--psc-distance", choices=("geodesic", "euclidean"), default="geodesic")
    g.add_argument("--pedestrians", default=None, help="track file or directory for --crowd replay")
    g.add_argument("--route", choices=("known", "online"), default="known",
                   help="where a route-following policy's route comes from: known (the scene's map, as A* has "
                        "it) or online (the map built from depth and odometry so far); point-goal policies "
                        "ignore it (default known)")


def world_config_from_args(args):
    from dataclasses import replace

    from huma.sim.config import make_world_config

    cfg = make_world_config(
        args.step_preset, args.crowd_preset, crowd_model=args.crowd,
        max_steps=args.max_steps, stop_ends_episode=not args.no_stop_end,
        collision_mode=args.collision, psc_distance=args.psc_distance,
    )
    if args.pedestrians:
        cfg = replace(cfg, crowd=replace(cfg.crowd, pedestrians=args.pedestrians))
    return cfg


def fit_world_to_policy(config, policy, route: str):
    """The world config with the sensors ``policy`` reads switched on: RGB for a reasoner that
    reads it, and the ``route`` observation from ``route`` for a route-following policy."""
    from dataclasses import replace

    if policy.needs_rgb and not config.rgb:
        config = replace(config, rgb=True)
    if policy.needs_route and config.route == "none":
        config = replace(config, route=route)
    return config


def add_policy_arguments(p: argparse.ArgumentParser) -> None:
    from huma.hybrid.reasoners import REASONER_NAMES
    from huma.hybrid.settings import HybridSettings
    from huma.hybrid.timing import TimingMode
    from huma.policies import POLICIES, POLICY_NAMES

    def hybrid(text: str, key: str, note: str = "") -> str:  # a hybrid flag's help, with its default
        return f"{text} (default {getattr(HybridSettings, key)}{note})"

    p.add_argument("--policy", choices=POLICY_NAMES, default="astar",
                   help="; ".join(f"{e.name}: {e.summary}" for e in POLICIES.values()) + " (default astar)")
    p.add_argument("--checkpoint", default=None,
                   help="RL checkpoint: a .safetensors file, or the shipped small (point goal) or small-route "
                        "(route follower); without it, small")
    p.add_argument("--sample", action="store_true", help="RL: sample actions instead of argmax")
    p.add_argument("--escape-stuck", action=argparse.BooleanOptionalAction, default=None,
                   help="RL: sample 8 moves (never STOP) whenever the robot is stuck (a full circle in place or 40 "
                        "steps without getting closer to the goal); default: on with argmax, off with --sample")
    p.add_argument("--teacher", action="append", default=[], metavar="FIELD=VALUE",
                   help="teacher/explorer: set a TeacherConfig field, e.g. w_ps=3 or actions=rl (the students' "
                        "four actions); repeatable")
    p.add_argument("--reasoner", default=None, help=hybrid(f"huma/vlm: {' | '.join(REASONER_NAMES)}", "reasoner"))
    p.add_argument("--model", default=None, help="reasoner model directory or served model name")
    p.add_argument("--adapter", default=None, help="PEFT LoRA adapter directory")
    p.add_argument("--base-url", default=None, help="OpenAI-compatible server URL")
    p.add_argument("--reasoner-deadline", type=float, default=None, metavar="SECONDS",
                   help="openai reasoner: wall-clock limit of one call, retries included (default: 30 s); "
                        "a miss is a fallback")
    p.add_argument("--prompt-card", default=None, metavar="DIR",
                   help="openai reasoner: the served model's prompt card (a directory or its huma_prompt.json; "
                        "default: --model's, when it is the directory the server loaded)")
    p.add_argument("--timing", default=None, help=hybrid(f"huma: {' | '.join(m.value for m in TimingMode)}", "timing"))
    p.add_argument("--latency", default=None,
                   help="huma: measured | served | fixed:SECONDS | lognormal:MEDIAN:SIGMA | default (per reasoner)")
    p.add_argument("--lead", type=float, default=None,
                   help=hybrid("huma, async timing: seconds beyond the expected latency the forecast looks ahead",
                               "lead"))
    p.add_argument("--think-clearance", type=float, default=None,
                   help=hybrid("huma, async timing: while thinking, a FORWARD this close (m) to a predicted person "
                               "runs as PAUSE", "think_clearance", "; 0 off"))
    p.add_argument("--theta", type=float, default=None, help=hybrid("huma: PSC_W switch threshold", "theta"))
    p.add_argument("--window", type=int, default=None, help=hybrid("huma: PSC_W window W", "window"))
    p.add_argument("--plan-length", type=int, default=None, help=hybrid("huma/vlm: actions per plan n", "plan_length"))
    p.add_argument("--modality", default=None, help="huma/vlm: fused-image input setting")
    p.add_argument("--stuck-turns", default=None,
                   help=hybrid("huma: also ask the reasoner after this many turns in place in a row", "stuck_turns",
                               "; off"))
    p.add_argument("--stuck-steps", default=None,
                   help=hybrid("huma: also ask it after this many steps without getting closer to the goal",
                               "stuck_steps", "; off"))


def hybrid_flag_keys() -> tuple[str, ...]:
    """The hybrid settings a ``huma eval`` flag of the same name sets (``--plan-length``: ``plan_length``)."""
    from huma.hybrid.settings import FIELDS

    return tuple(k for k, f in FIELDS.items() if f.metadata["flag"] == f"--{k.replace('_', '-')}")


def policy_spec_from_args(args):
    from huma.bench.runner import PolicySpec
    from huma.policies import policy_entry

    policy = policy_entry(args.policy)
    kw: dict = {}
    if args.escape_stuck is not None and not policy.learned:
        raise HumaError(f"--escape-stuck/--no-escape-stuck apply to --policy rl only (the hybrid has its own stuck "
                        f"trigger), not {args.policy!r}")
    if args.teacher:
        if not policy.teacher_config:
            raise HumaError(f"--teacher applies to --policy teacher or explorer, not {args.policy!r}")
        from huma.policies.teacher import parse_teacher_overrides

        kw.update(parse_teacher_overrides(args.teacher))
    if policy.learned:
        if args.checkpoint:
            kw["checkpoint"] = args.checkpoint
        if args.sample:
            kw["deterministic"] = False
        if args.escape_stuck is not None:
            kw["escape_stuck"] = args.escape_stuck
    if policy.reasoning:
        for key in hybrid_flag_keys():
            v = getattr(args, key)
            if v is not None:
                kw[key] = v
        if args.sample:
            kw["deterministic"] = False
    return PolicySpec(args.policy, kw)


# ------------------------------------------------------------------ commands
def cmd_eval(args) -> int:
    from huma.bench.runner import evaluate, parse_shard, summarize
    from huma.sim.sets import load_episode_set
    from huma.bench.tables import markdown_table
    from huma.sim.metrics import outcome_breakdown
    from huma.sim.social import SOCIAL_COLUMNS, aggregate_social

    if args.workers < 1:
        raise HumaError(f"--workers must be >= 1, got {args.workers}")
    shard = parse_shard(args.shard)
    config = world_config_from_args(args)
    episodes = load_episode_set(args.episodes, humans=args.humans, limit=args.limit)
    preflight(episodes, args.episodes)
    spec = policy_spec_from_args(args)
    policy = spec.build()  # fail fast on a missing checkpoint or reasoner, before any episode runs
    config = fit_world_to_policy(config, policy, args.route)
    traced = plot_ids(args.plot, episodes)
    rows = evaluate(spec, episodes, config, args.out, workers=args.workers, seed=args.seed, shard=shard,
                    force_new=args.force_new, options={"humans": args.humans}, traced=traced)
    summary = {"method": spec.display, **summarize(rows)}
    cols = ["method", "episodes", "SR", "SPL", "PSC", "H-Coll", "RoboSense", "steps/s"]
    cols += [k for k in ("vlm_calls", "vlm_step_share", "vlm_ms_per_call", "vlm_fallbacks") if k in summary]
    print(markdown_table([summary], cols))
    print("RoboSense = 0.4·SR + 0.3·SPL + 0.3·PSC (the RoboSense 2025 social-navigation score; docs/benchmark.md)")
    print("\nsocial metrics (episode means; docs/benchmark.md names each definition):")
    print(markdown_table([{"method": spec.display, **aggregate_social(rows)}], ["method", *SOCIAL_COLUMNS]))
    print("\nby outcome:")
    print(markdown_table(outcome_breakdown(rows), ["outcome", "episodes", "PSC", "steps"]))
    print(f"per-episode results: {Path(args.out) / 'episodes.jsonl'}")
    if traced:
        from huma.bench.episode_plot import plot_run

        ran = {r["episode_id"] for r in rows}
        for picture in plot_run(args.out, [e.episode_id for e in episodes if e.episode_id in traced & ran]):
            print(f"picture: {picture}")
    return 0


def plot_ids(text: str | None, episodes) -> frozenset:
    """The episode ids ``--plot`` names: a count K (the first K episodes) or ids separated by commas."""
    if text is None:
        return frozenset()
    if text.isdigit():
        return frozenset(e.episode_id for e in episodes[: int(text)])
    ids = [i for i in text.split(",") if i]
    known = {e.episode_id for e in episodes}
    unknown = [i for i in ids if i not in known]
    if unknown or not ids:
        raise HumaError(f"--plot {text!r}: expected a count or episode ids of the set separated by commas; "
                        f"unknown {unknown[:3]}")
    return frozenset(ids)


def cmd_compare(args) -> int:
    from huma.bench.compare import outcome_transitions, pair_rows, paired_differences, read_run, social_differences
    from huma.bench.tables import markdown_table

    rows_a, rows_b = read_run(args.run_a), read_run(args.run_b)
    pa, pb = pair_rows(rows_a, rows_b)
    if len(pa) < max(len(rows_a), len(rows_b)):
        print(f"compared on the {len(pa)} episodes both ran (A has {len(rows_a)}, B has {len(rows_b)})")
    table = paired_differences(pa, pb, samples=args.samples, level=args.level, seed=args.seed, unit=args.unit)
    def name(rows, path):
        return rows[0].get("method") or str(path)
    scenes = len({r["scene_id"] for r in pa})
    print(f"A = {name(pa, args.run_a)} ({args.run_a}), B = {name(pb, args.run_b)} ({args.run_b}), "
          f"{len(pa)} episodes on {scenes} scene{'s' * (scenes != 1)}, resampling {args.unit}s")
    interval = f"{100 * args.level:g} % interval"
    social = social_differences(pa, pb, samples=args.samples, level=args.level, seed=args.seed, unit=args.unit)
    for row in table + social:
        row[interval] = f"[{row['low']:+.2f}, {row['high']:+.2f}]"
        row["P(A − B > 0)"] = row["share_above"]
    columns = ["metric", "episodes", "A", "B", "A − B", interval, "P(A − B > 0)"]
    print(markdown_table(table, columns))
    print("\nwhere the PSC difference comes from (its shares add up to A − B):")
    print(markdown_table(outcome_transitions(pa, pb), ["A ended", "B ended", "episodes", "PSC A", "PSC B",
                                                       "steps A", "steps B", "PSC share"]))
    if social:
        print("\nsocial metrics (own units; over the episodes where both have a value; docs/benchmark.md):")
        print(markdown_table(social, columns))
    if args.plot:
        from huma.bench.episode_plot import plot_episode_pair
        from huma.bench.traces import read_trace

        out = Path(args.plot_out or f"compare_{args.plot}.png")
        plot_episode_pair(read_trace(args.run_a, args.plot), read_trace(args.run_b, args.plot), out)
        print(f"picture: {out}")
    return 0


def preflight(episodes, source: str) -> None:
    """Check every episode against its scene before any episode runs (one clear line if not)."""
    from huma.sim.generate import check_episode
    from huma.sim.scenes import load_episode_scene

    for e in episodes:
        check_episode(load_episode_scene(e), e, source=source)


def cmd_generate(args) -> int:
    from huma.sim.build_sets import generate_from_maps, generate_procedural
    from huma.sim.episodes import save_episodes
    from huma.sim.generate import GeneratorConfig

    if args.num < 1:
        raise HumaError(f"--num must be >= 1, got {args.num}")
    lo, hi = args.distance or GeneratorConfig.distance_range
    if not 0 < lo < hi:
        raise HumaError(f"--distance needs 0 < MIN < MAX, got {lo} {hi}")
    cfg = GeneratorConfig(distance_range=(lo, hi), human_count=args.humans, density=args.density,
                          shrink_small_scenes=args.distance is None or not args.map)
    out = Path(args.out)
    if args.crowd == "replay":
        from huma.sim.crowd.replay import generate_replay_episodes

        if not args.pedestrians:
            raise HumaError("--crowd replay needs --pedestrians FILE_OR_DIR")
        episodes = generate_replay_episodes(args.pedestrians, args.num, args.seed, out)
    elif args.map:
        paths = [Path(m) for m in args.map]
        for m in paths:
            if not m.exists():
                raise HumaError(f"{m}: map YAML does not exist")
        episodes = generate_from_maps(paths, args.num, args.seed, cfg, out)
    elif args.procedural:
        per = -(-args.num // args.procedural)
        seeds = range(args.first_seed, args.first_seed + args.procedural)
        episodes = generate_procedural(seeds, per, args.seed, cfg, kind=args.kind)[: args.num]
    else:
        raise HumaError("say where episodes come from: --map YAML, --procedural N_LAYOUTS or --crowd replay")
    save_episodes(episodes, out)
    print(f"wrote {len(episodes)} episodes to {out}")
    return 0


def cmd_build_sets(args) -> int:
    from huma.sim.build_sets import build_builtin_sets

    for p in build_builtin_sets(args.names or None):
        print(f"wrote {p}")
    return 0


def _parse_episode_ref(ref: str, humans: int | None = None):
    from huma.sim.sets import load_episode_set

    name, _, index = ref.rpartition(":") if ref.rpartition(":")[2].isdigit() else (ref, "", "0")
    episodes = load_episode_set(name, humans=humans)
    k = int(index)
    if not 0 <= k < len(episodes):
        raise HumaError(f"{ref}: episode index must be in 0..{len(episodes) - 1}")
    return episodes, k


def cmd_render(args) -> int:
    from huma.bench.video import record_episode
    from huma.sim.env import SocialNavEnv

    episodes, k = _parse_episode_ref(args.episode, args.humans)
    policy = policy_spec_from_args(args).build()
    env = SocialNavEnv(episodes, fit_world_to_policy(world_config_from_args(args), policy, args.route), seed=args.seed)
    row = record_episode(env, policy, k, args.out)
    print(f"wrote {args.out}: success={row['success']} spl={row['spl']:.2f} psc={row['psc']:.2f} "
          f"human_collision={row['human_collision']} steps={row['steps']}")
    return 0


def cmd_demo(args) -> int:
    from huma.bench.demo import run_demo

    return run_demo(args)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The ``huma`` parser; with ``command`` (``huma CMD ...``), only the group module that adds CMD
    is imported (``COMMAND_GROUPS``), all of them otherwise."""
    parser = argparse.ArgumentParser(prog="huma", description="Hybrid social robot navigation.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("demo", help="the main job: run the default navigator on built-in episodes, print metrics, write a video")
    p.add_argument("--out", default="out/demo")
    p.add_argument("--episodes", default="smoke")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--no-video", action="store_true")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("eval", help="evaluate a policy on an episode set; one JSON line per episode")
    add_policy_arguments(p)
    p.add_argument("--episodes", default="val", help="built-in set (val, test, train, smoke) or a .json.gz file")
    p.add_argument("--out", required=True,
                   help="output directory; re-running with the same settings resumes (other settings are refused)")
    p.add_argument("--force-new", action="store_true",
                   help="start --out afresh: delete its episode rows and run record, then run every episode")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--shard", default=None, help="i/N: run every N-th episode starting at i")
    p.add_argument("--limit", type=int, default=None, help="only the first N episodes")
    p.add_argument("--plot", default=None, metavar="K|ID,ID",
                   help="keep the trajectory of the first K episodes (or of these ids) in OUT/trajectories and draw "
                        "each in OUT/plots: the robot's path by who drove, the people's paths, intrusions, collisions")
    add_world_arguments(p)
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser("compare", help="paired bootstrap intervals for the metric differences of two eval runs")
    p.add_argument("run_a", help="a 'huma eval --out' folder (or its episodes.jsonl)")
    p.add_argument("run_b", help="another run on the same episodes")
    p.add_argument("--samples", type=int, default=10000, help="bootstrap resamples")
    p.add_argument("--level", type=float, default=0.95, help="interval coverage")
    p.add_argument("--unit", default="scene", help="what the bootstrap resamples: scene (default) or episode")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--plot", default=None, metavar="EPISODE_ID",
                   help="draw this episode from both runs side by side (both must have run it with 'huma eval --plot')")
    p.add_argument("--plot-out", default=None, help="the picture's path (default compare_EPISODE_ID.png)")
    p.set_defaults(func=cmd_compare)

    ep = sub.add_parser("episodes", help="make episode files").add_subparsers(dest="episodes_command", required=True)
    p = ep.add_parser("generate", help="generate episodes from ROS maps, procedural layouts or pedestrian tracks")
    p.add_argument("--map", nargs="+", default=None, help="ROS map_server YAML file(s)")
    p.add_argument("--procedural", type=int, default=None, metavar="N_LAYOUTS")
    p.add_argument("--kind", default="mixed", help="procedural layout kind: home, office, open_office or mixed")
    p.add_argument("--first-seed", type=int, default=300000, help="first procedural layout seed")
    p.add_argument("--crowd", choices=("replay",), default=None)
    p.add_argument("--pedestrians", default=None)
    p.add_argument("--num", type=int, required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--humans", type=int, default=None, help="fixed human count (default: from the free area)")
    p.add_argument("--density", choices=("falcon", "dense"), default="falcon",
                   help="human count from the free area: falcon (Falcon's rule, at most 6) or dense (a fixed "
                        "number of people per 10 m2 of floor, for corridors and lobbies; docs/simulator.md)")
    p.add_argument("--distance", type=float, nargs=2, default=None, metavar=("MIN", "MAX"),
                   help="geodesic start-goal distance range in metres (default 4 15); on a layout too small for "
                        "it, 20-80 %% of the layout's longest distance is used, except that an explicit range with "
                        "--map is honoured or refused with the reason")
    p.add_argument("--out", required=True)
    p.set_defaults(func=cmd_generate)
    from huma.cli.pedestrians import add_import_habitat

    add_import_habitat(ep)
    p = ep.add_parser("build-sets", help="regenerate the built-in sets shipped in huma/assets/episodes")
    p.add_argument("names", nargs="*", help="val, test, train, smoke, dense (default: all)")
    p.set_defaults(func=cmd_build_sets)

    p = sub.add_parser("render", help="write a video (GIF or MP4) of one episode")
    p.add_argument("episode", help="SET_OR_FILE[:INDEX], e.g. smoke:0")
    add_policy_arguments(p)
    p.add_argument("--out", default="out/episode.gif")
    p.add_argument("--seed", type=int, default=0)
    add_world_arguments(p)
    p.set_defaults(func=cmd_render)

    known = set(sub.choices) | {name for names in COMMAND_GROUPS.values() for name in names}
    for module, names in COMMAND_GROUPS.items():
        if command is None or command in names or command not in known:  # unknown: argparse lists all
            importlib.import_module(module).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    args = build_parser(command).parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except HumaError as exc:
        if args.debug:
            raise
        print(f"huma: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("huma: interrupted; re-run the same command to resume", file=sys.stderr)
        return 130

