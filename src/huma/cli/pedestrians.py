"""CLI for the real-world pieces: ``huma episodes import-habitat`` and ``huma pedestrians stats``.

The lead wires them in: ``add_import_habitat(episodes_subparsers)`` under ``huma episodes`` and
``register(subparsers)`` for the top-level ``huma pedestrians`` group.
"""

from __future__ import annotations

import json
from pathlib import Path

from huma.errors import HumaError


def add_import_habitat(episodes_subparsers) -> None:
    """Add ``huma episodes import-habitat`` to the ``huma episodes`` sub-parsers."""
    p = episodes_subparsers.add_parser(
        "import-habitat", help="convert Social-HM3D / Social-MP3D (PointNav-v1) episodes to a huma episode file"
    )
    p.add_argument("--episodes", required=True, help="split folder ({split}.json.gz + content/) or a .json.gz file")
    p.add_argument("--scenes", required=True, help="scene dataset folder (holds hm3d/..., mp3d/...)")
    p.add_argument("--out", required=True, help="output episode file (.json.gz)")
    p.add_argument("--quaternion-order", choices=("auto", "xyzw", "wxyz"), default="auto",
                   help="start_rotation order (auto: read off the file; Habitat writes xyzw)")
    p.add_argument("--up", choices=("y", "z"), default="y", help="mesh up axis (Habitat: y)")
    p.add_argument("--snap", type=float, default=0.2,
                   help="move a start/goal at most this far (m) onto the navigable grid; farther skips")
    p.set_defaults(func=cmd_import_habitat)


def cmd_import_habitat(args) -> int:
    from huma.sim.habitat_import import import_habitat
    from huma.sim.mesh import MeshConfig

    if args.snap < 0:
        raise HumaError(f"--snap must be >= 0, got {args.snap}")
    report = import_habitat(args.episodes, args.scenes, args.out, quaternion_order=args.quaternion_order,
                            snap_m=args.snap, mesh_config=MeshConfig(up=args.up))
    for line in report.summary_lines():
        print(line)
    if not report.episodes:
        raise HumaError(f"{args.episodes}: no episode could be imported (see the reasons above)")
    out = Path(args.out)
    report_path = out.with_name(out.name.split(".")[0] + "_import_report.json")
    report_path.write_text(json.dumps(report.to_json(), indent=1))
    print(f"wrote {len(report.episodes)} episodes to {out}; full report {report_path}")
    return 0


def register(subparsers) -> None:
    """Add ``huma pedestrians stats`` (speed and distance statistics of real tracks)."""
    group = subparsers.add_parser("pedestrians", help="real pedestrian tracks (ETH/UCY format)")
    sub = group.add_subparsers(dest="pedestrians_command", required=True)
    p = sub.add_parser("stats", help="speed distribution and minimum distances of real pedestrians")
    p.add_argument("tracks", help="a track file or a directory of them")
    p.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    p.set_defaults(func=cmd_stats)


def cmd_stats(args) -> int:
    from huma.sim.pedestrians import crowd_statistics, pooled_statistics, read_tracks, track_files

    stats = [crowd_statistics(read_tracks(f)) for f in track_files(args.tracks)]
    rows = stats + ([pooled_statistics(stats)] if len(stats) > 1 else [])
    head = ("| file | people | walking speed p5/p50/p95 m/s | person mean speed mean±sd (p5-p95) | standing "
            "| nearest p5/p50 m | < 1 m | person min p5/p50/p95 m |")
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for r in rows:
        s, ps, nn, pm = r["speed"], r["person_speed"], r["nearest"], r["person_min"]
        print(f"| {r['file']} | {r['people']} | {s['p5']:.2f}/{s['p50']:.2f}/{s['p95']:.2f} "
              f"| {ps['mean']:.2f}±{ps['std']:.2f} ({ps['p5']:.2f}-{ps['p95']:.2f}) | {r['standing_share']:.0%} "
              f"| {nn['p5']:.2f}/{nn['p50']:.2f} | {r['nearest_below_1m']:.0%} "
              f"| {pm['p5']:.2f}/{pm['p50']:.2f}/{pm['p95']:.2f} |")
    if args.json:
        Path(args.json).write_text(json.dumps([{k: v for k, v in r.items() if k != "_samples"} for r in rows],
                                              indent=1))
        print(f"wrote {args.json}")
    return 0
