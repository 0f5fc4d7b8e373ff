"""``huma bench``: the main table and every ablation, in one resumable command.

    huma bench --workers 2                    # full: val (300) + real maps, all ablations
    huma bench --quick                        # smoke-sized, for the demo and CI (≤ 5 min)
    huma bench --shard 0/4 --out r0 ...       # one of four shards (any job launcher)
    torchrun --nproc-per-node 4 -m huma.cli bench --shard auto ...   # RANK/WORLD_SIZE -> OUT/shards/RANK
    huma bench --merge r0 r1 r2 r3 --out results ...   # join shards, then write the tables

Outputs under ``--out`` (default ``results``): ``runs/<set>/<run>/episodes.jsonl`` (one line per
episode, written as it finishes; re-running skips finished episodes), ``episodes/maps.json.gz``
(the real-map set, built once from ``--maps``), ``tables/*.md|csv``, ``plots/*.png`` and
``RESULTS.md`` (every table with the command, date and machine). Wire in with
``huma.cli.bench.register(subparsers)``.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import platform
import shlex
import sys
import time
from dataclasses import replace
from datetime import datetime, timezone
from pathlib import Path

from tqdm import tqdm

from huma.bench import paper
from huma.bench.paper import BenchSettings, EpisodeSet, Run, Table
from huma.bench.run_record import file_digest
from huma.bench.runner import evaluate, merge_results, parse_shard, read_rows, summarize
from huma.sim.sets import BUILTIN_SETS
from huma.bench.tables import csv_table, markdown_table
from huma.errors import HumaError

DEFAULT_MAPS = Path("..") / "shared" / "data" / "maps"
TABLE_NAMES = ("main", "route", *paper.ABLATIONS, *paper.OPT_IN_TABLES)
MIN_EPISODES_PER_WORKER = 8


def register(subparsers) -> None:
    from huma.cli.main import add_world_arguments

    p = subparsers.add_parser("bench", help="the paper's main table and ablations (resumable, parallel, shardable)")
    p.add_argument("--out", default="results", help="results folder (re-running resumes)")
    p.add_argument("--quick", action="store_true", help="smoke-sized run (≤ 5 min) for the demo and CI")
    p.add_argument("--set", dest="sets", action="append", default=None, metavar="SET_OR_FILE",
                   help="episode set: built-in name or PointNv-v1 .json.gz file (repeatable; default val, "
                        "or smoke with --quick)")
    p.add_argument("--maps", nargs="+", default=None, metavar="YAML_OR_DIR",
                   help=f"ROS map_server maps for the real-map set (default {DEFAULT_MAPS})")
    p.add_argument("--no-maps", action="store_true", help="no real-map set")
    p.add_argument("--map-episodes", type=int, default=None, help="episodes in the real-map set (150; quick 6)")
    p.add_argument("--fast-policy", default="rl", help="the hybrid's fast policy and baseline row (default rl)")
    p.add_argument("--checkpoint", default=None, help="RL checkpoint (default: the shipped one)")
    p.add_argument("--reasoner", default="shipped",
                   help="reasoner of the vlm/huma rows: shipped | transformers | openai | teacher | none")
    p.add_argument("--model", default=None)
    p.add_argument("--adapter", default=None)
    p.add_argument("--base-url", default=None)
    p.add_argument("--reasoner-deadline", type=float, default=None, metavar="SECONDS",
                   help="openai reasoner: wall-clock limit of one call (default 30); a miss is a fallback")
    p.add_argument("--tables", default=None,
                   help=f"comma-separated subset of {','.join(TABLE_NAMES)} (default: all but "
                        f"{', '.join(paper.OPT_IN_TABLES)})")
    p.add_argument("--vlm-episodes", type=int, default=None, help="episodes per set for shipped-reasoner rows (50)")
    p.add_argument("--ablation-episodes", type=int, default=None, help="episodes for ablations (150)")
    p.add_argument("--modality-episodes", type=int, default=None, help="episodes for the modality ablation (30)")
    p.add_argument("--limit", type=int, default=None, help="cap every run at N episodes (tests)")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--shard", default=None,
                   help="i/N: run every N-th episode of every run; 'auto' reads RANK and WORLD_SIZE (torchrun) "
                        "and writes to OUT/shards/RANK")
    p.add_argument("--merge", nargs="+", default=None, metavar="SHARD_DIR", help="join shard folders into --out")
    p.add_argument("--force-new", action="store_true",
                   help="start every run folder this invocation uses afresh (delete its rows and run record)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-plots", action="store_true")
    add_world_arguments(p)
    p.set_defaults(func=cmd_bench)


# ------------------------------------------------------------------ settings from flags
def _positive(name: str, value: int | None) -> int | None:
    if value is not None and value < 1:
        raise HumaError(f"--{name} must be >= 1, got {value}")
    return value


def _map_paths(args) -> list[Path]:
    if args.no_maps:
        if args.maps:
            raise HumaError("--maps and --no-maps exclude each other")
        return []
    paths = []
    for m in args.maps or [str(DEFAULT_MAPS)]:
        p = Path(m)
        if p.is_dir():
            paths += sorted(p.glob("*.yaml"))
        elif p.is_file():
            paths.append(p)
        else:
            raise HumaError(f"{m}: no such map YAML or folder (pass --maps DIR, or --no-maps)")
    if not paths:
        raise HumaError(f"{', '.join(args.maps or [str(DEFAULT_MAPS)])}: no map YAML files found")
    return paths


def build_map_set(paths: list[Path], num: int, seed: int, out: Path) -> Path:
    """The real-map episode file in the results folder, built once (a different recipe is an error)."""
    from huma.sim.build_sets import generate_from_maps
    from huma.sim.episodes import save_episodes
    from huma.sim.generate import GeneratorConfig

    target = out / "episodes" / "maps.json.gz"
    # names and content hashes, not paths: the same maps elsewhere (another clone, CI) match
    recipe = {"maps": [p.name for p in paths], "sha1": [file_digest(p) for p in paths],
              "num": num, "seed": seed}
    stamp = target.with_name("maps.recipe.json")
    if target.exists() and stamp.exists():
        if json.loads(stamp.read_text()) != recipe:
            raise HumaError(f"{target} was built from other maps/--map-episodes/--seed; use another --out")
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    save_episodes(generate_from_maps(paths, num, seed, GeneratorConfig(), target, progress=False), target)
    stamp.write_text(json.dumps(recipe, indent=1))
    return target


def settings_from_args(args, out: Path) -> BenchSettings:
    for name in ("map_episodes", "vlm_episodes", "ablation_episodes", "modality_episodes", "limit", "workers"):
        _positive(name.replace("_", "-"), getattr(args, name))
    quick = args.quick
    sources = args.sets or (["smoke"] if quick else ["val"])
    sets = [EpisodeSet(s if s in BUILTIN_SETS else Path(s).name.split(".")[0], s, s) for s in sources]
    maps = _map_paths(args)
    if maps:
        num = args.map_episodes or (6 if quick else 150)
        sets.append(EpisodeSet("maps", str(build_map_set(maps, num, args.seed, out)),
                               f"real maps ({', '.join(p.stem for p in maps)})"))
    names = [s.name for s in sets]
    if len(set(names)) != len(names):
        raise HumaError(f"episode sets need distinct names, got {names}")
    reasoner = None
    if args.reasoner != "none":
        reasoner = {"reasoner": args.reasoner}
        for key in ("model", "adapter", "base_url", "reasoner_deadline"):
            if getattr(args, key) is not None:
                reasoner[key] = getattr(args, key)
    def pick(given, full, q):
        return given if given is not None else (q if quick else full)
    return BenchSettings(
        sets=tuple(sets),
        fast_policy=args.fast_policy,
        checkpoint=args.checkpoint,
        reasoner=reasoner,
        vlm_episodes=pick(args.vlm_episodes, 50, None),
        ablation_set=sets[0].name,
        ablation_episodes=pick(args.ablation_episodes, 150, None),
        modality_episodes=pick(args.modality_episodes, 30, 3),
        limit=args.limit,
    )


def selected_tables(args, s: BenchSettings) -> list[Table]:
    only = None
    if args.tables:
        only = tuple(t.strip() for t in args.tables.split(",") if t.strip())
        bad = [t for t in only if t not in TABLE_NAMES]
        if bad:
            raise HumaError(f"--tables: unknown table(s) {', '.join(bad)}; expected {', '.join(TABLE_NAMES)}")
    return paper.all_tables(s, only)


def check_policies(runs: list[Run]) -> None:
    """Build one policy per distinct recipe family, so a missing checkpoint or reasoner fails now."""
    seen = set()
    for run in runs:
        kw = run.spec.kwargs
        family = (run.spec.name, kw.get("reasoner"), kw.get("model"), kw.get("adapter"), kw.get("base_url"),
                  kw.get("checkpoint"), kw.get("fast_policy"), kw.get("modality"))
        if family not in seen:
            seen.add(family)
            run.spec.build()


# ------------------------------------------------------------------ running
def unique_runs(tables: list[Table]) -> list[Run]:
    runs: dict[str, Run] = {}
    for t in tables:
        for _, run in t.rows:
            runs.setdefault(run.key, run)
    return list(runs.values())


def run_all(runs: list[Run], s: BenchSettings, config, out: Path, workers: int, shard, seed: int,
            progress: bool = True, force_new: bool = False) -> dict[str, dict]:
    """Evaluate every run (resuming) and return table cells per run key.

    A run with enough episodes shares its episodes over a pool of ``workers``. Smaller runs (all
    of ``--quick``) would spend longer spawning a pool than running, so they run side by side
    instead, one whole run per process; each still writes its own episodes file, so the tables
    are those of a serial run.
    """
    from huma.sim.sets import load_episode_set

    episodes = {es.name: load_episode_set(es.source) for es in s.sets}
    jobs = []
    for run in runs:
        eps = paper.subsample(episodes[run.set_name], run.limit)
        cfg = replace(config, **dict(run.world)) if run.world else config
        pool_size = workers if len(eps) >= MIN_EPISODES_PER_WORKER * workers else 1
        jobs.append((run, eps, cfg, pool_size))
    small = [(run.spec, eps, cfg, out / "runs" / run.key, seed, shard, force_new)
             for run, eps, cfg, pool_size in jobs if pool_size == 1]
    side_by_side = workers > 1 and len(small) > 1
    if side_by_side:
        _evaluate_side_by_side(small, workers, progress)
    cells = {}
    for run, eps, cfg, pool_size in jobs:
        fresh = force_new and not (side_by_side and pool_size == 1)  # those were started afresh side by side
        rows = evaluate(run.spec, eps, cfg, out / "runs" / run.key, workers=pool_size, seed=seed, shard=shard,
                        progress=progress, force_new=fresh)
        order = {e.episode_id: k for k, e in enumerate(eps)}
        rows.sort(key=lambda r: order[r["episode_id"]])
        cells[run.key] = paper.summary_cells(summarize(rows))
    return cells


def _evaluate_run(job: tuple) -> None:
    spec, eps, cfg, out_dir, seed, shard, force_new = job
    evaluate(spec, eps, cfg, out_dir, seed=seed, shard=shard, progress=False, force_new=force_new)


def _evaluate_side_by_side(jobs: list[tuple], workers: int, progress: bool) -> None:
    with mp.get_context("spawn").Pool(workers) as pool:
        for _ in tqdm(pool.imap_unordered(_evaluate_run, jobs), total=len(jobs), desc="small runs",
                      unit="run", disable=not progress):
            pass
        pool.close()
        pool.join()


def merge_shards(shard_dirs: list[str], runs: list[Run], out: Path) -> None:
    for run in runs:
        parts = [Path(d) / "runs" / run.key for d in shard_dirs]
        have = [p for p in parts if (p / "episodes.jsonl").exists()]
        if have:
            existing = out / "runs" / run.key
            merge_results(have + ([existing] if read_rows(existing / "episodes.jsonl") else []), existing)


# ------------------------------------------------------------------ outputs
def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, Python {platform.python_version()}"


def write_outputs(tables: list[Table], s: BenchSettings, cells: dict, out: Path, command: str, elapsed: float,
                  plots: bool) -> str:
    (out / "tables").mkdir(parents=True, exist_ok=True)
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    parts = [
        "# huma benchmark results",
        "",
        f"Command: `{command}`  ",
        f"Date: {stamp}  ",
        f"Machine: {machine()}  ",
        f"Wall time of this invocation: {elapsed / 60:.1f} min (finished episodes are not redone on resume)",
        "",
        "Sets: " + "; ".join(f"`{es.name}` = {es.label}" for es in s.sets),
        "",
    ]
    rendered = {}
    for t in tables:
        rows, columns = (paper.render_main(t, s.sets, cells) if t.name in ("main", "route") else paper.render_ablation(t, cells))
        rendered[t.name] = rows
        md = markdown_table(rows, columns)
        (out / "tables" / f"{t.name}.md").write_text(md + "\n")
        (out / "tables" / f"{t.name}.csv").write_text(csv_table(rows, columns))
        parts += [f"## {t.title}", "", md, ""]
        if t.note:
            parts += [t.note, ""]
    if plots:
        from huma.bench.plots import plot_latency, plot_theta, plot_timing

        (out / "plots").mkdir(exist_ok=True)
        if "theta" in rendered:
            sweep = [r for r in rendered["theta"] if r["W"] == str(paper.THETA_WINDOW)]
            plot_theta(sweep, out / "plots" / "theta.png")
            parts += ["![SR and H-Coll against VLM steps over θ](plots/theta.png)", ""]
        if "timing" in rendered:
            plot_timing(rendered["timing"], out / "plots" / "timing.png")
            parts += ["![SR by timing mode](plots/timing.png)", ""]
        if "latency" in rendered:
            plot_latency(rendered["latency"], out / "plots" / "latency.png")
            parts += ["![SR and H-Coll against latency](plots/latency.png)", ""]
    text = "\n".join(parts)
    (out / "RESULTS.md").write_text(text)
    return text


def command_line(argv: list[str]) -> str:
    """The command for RESULTS.md, with any URL's ``user:password@`` redacted."""
    from huma.reasoning.backends.bounded_http import redact_credentials

    return redact_credentials("huma " + " ".join(shlex.quote(a) for a in argv)) if argv else "huma bench"


def cmd_bench(args) -> int:
    from huma.cli.main import world_config_from_args

    started = time.perf_counter()
    out = Path(args.out)
    if args.shard == "auto":
        rank, world = os.environ.get("RANK"), os.environ.get("WORLD_SIZE")
        if rank is None or world is None:
            raise HumaError("--shard auto needs RANK and WORLD_SIZE in the environment (set by torchrun)")
        args.shard, out = f"{rank}/{world}", out / "shards" / rank
    shard = parse_shard(args.shard)
    if args.merge and args.shard:
        raise HumaError("--merge joins finished shards; do not combine it with --shard")
    if args.merge and args.force_new:
        raise HumaError("--merge joins finished shards; --force-new would delete the joined rows")
    config = world_config_from_args(args)
    s = settings_from_args(args, out)
    tables = selected_tables(args, s)
    runs = unique_runs(tables)
    check_policies(runs)  # before any episode runs
    if args.merge:
        merge_shards(args.merge, runs, out)
    cells = run_all(runs, s, config, out, args.workers, shard, args.seed, progress=sys.stderr.isatty(),
                    force_new=args.force_new)
    if shard != (0, 1):
        print(f"shard {args.shard} done in {(time.perf_counter() - started) / 60:.1f} min; "
              f"join the shards with: huma bench --merge SHARD_DIRS... --out {out} (same flags)")
        return 0
    print(write_outputs(tables, s, cells, out, command_line(sys.argv[1:]), time.perf_counter() - started,
                        not args.no_plots))
    return 0
