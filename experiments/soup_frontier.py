"""Plot SR, PSC and H-Coll against the mixing weight α of a weight average ``(1 − α)·A + α·B``.

Each ``--line NAME ALPHA DIR`` is one ``huma eval --out DIR`` folder (its ``episodes.jsonl``) of
the average at ``α``; runs with the same NAME (an episode set) form one line. Each
``--reference NAME LABEL DIR`` is drawn as a dashed level in NAME's colour (A* for the quality
target of issue 3: SR above A*'s, PSC at least A*'s, H-Coll below A*'s). Results and the
command: docs/rl-experiments.md, "Averaging weights along one lineage".

    python experiments/soup_frontier.py --line val 0.6 DIR ... --reference val astar DIR --out PNG
"""

from __future__ import annotations

import argparse
from pathlib import Path

from huma.bench.runner import read_rows, summarize
from huma.errors import HumaError

METRICS = ("SR", "PSC", "H-Coll")


def summary_of(folder: str) -> dict:
    """SR, SPL, PSC and H-Coll of one evaluation folder, with a one-line error when it is empty."""
    rows = read_rows(Path(folder) / "episodes.jsonl")
    if not rows:
        raise HumaError(f"{folder}/episodes.jsonl: no episodes (expected the --out folder of a huma eval run)")
    return summarize(rows)


def plot(lines: list[list[str]], references: list[list[str]], title: str, out: Path) -> Path:
    from huma.bench.plots import save_figure  # sets the Agg backend before pyplot loads
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(name for name, _, _ in lines))
    colours = {name: f"C{i}" for i, name in enumerate(names)}
    fig, axes = plt.subplots(1, len(METRICS), figsize=(11, 3.6))
    for name in names:
        try:
            points = sorted((float(a), summary_of(d)) for n, a, d in lines if n == name)
        except ValueError:
            raise HumaError(f"--line {name}: ALPHA must be a number") from None
        for ax, metric in zip(axes, METRICS):
            ax.plot([a for a, _ in points], [s[metric] for _, s in points], "-o", ms=4,
                    color=colours[name], label=name)
    for name, label, folder in references:
        if name not in colours:
            raise HumaError(f"--reference {name!r}: no --line of that name (have {names})")
        s = summary_of(folder)
        for ax, metric in zip(axes, METRICS):
            ax.axhline(s[metric], ls="--", lw=0.9, color=colours[name], label=f"{label}, {name}")
    for ax, metric in zip(axes, METRICS):
        ax.set_xlabel("α")
        ax.set_ylabel(f"{metric} (%)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    return save_figure(fig, out)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--line", nargs=3, action="append", required=True, metavar=("NAME", "ALPHA", "DIR"))
    p.add_argument("--reference", nargs=3, action="append", default=[], metavar=("NAME", "LABEL", "DIR"))
    p.add_argument("--title", default="")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    try:
        print(f"wrote {plot(args.line, args.reference, args.title, args.out)}")
    except HumaError as e:
        raise SystemExit(f"soup_frontier: {e}") from None


if __name__ == "__main__":
    main()
