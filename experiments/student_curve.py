"""Plot SR against PSC for every RL student scored on the 300-episode selection set.

The points are the selection-set rows of docs/rl-experiments.md (each row names its section in
the CSV's last column), with the argmax: the students, the PPO runs, the four-action
labellers they imitate and A*; the "escape" points take the argmax with ``--escape-stuck``. The shaded corner is where the quality target of issue 3 would hold on this set (SR above
A*'s, PSC at least A*'s); the H-Coll target (below A*'s 59.67) holds for every point here.

    python experiments/student_curve.py --out docs/rl_student_curve.png
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from huma.errors import HumaError

HERE = Path(__file__).resolve().parent
COLUMNS = ("name", "group", "SR", "SPL", "PSC", "H-Coll", "section")
STYLE = {"student": ("C0", "o"), "PPO": ("C1", "s"), "escape": ("C3", "D"), "labeller": ("C2", "^"),
         "baseline": ("k", "*")}
LABELLED = ("W0", "SL1", "PS1", "W6", "PC1", "0.5 SL1 0.5 PC1", "SP1", "teacher four actions",
            "teacher four actions w_ps 3 w_prox 0.5", "PS4-50", "PS1 escape", "PS4-50 escape",
            "PS6-350 escape (shipped)")


def read_points(path: Path) -> list[dict]:
    """The CSV's rows with numbers as floats; a one-line error names a bad file, column or value."""
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        if tuple(reader.fieldnames or ()) != COLUMNS:
            raise HumaError(f"{path}: expected the columns {','.join(COLUMNS)}, got {reader.fieldnames}")
        rows = list(reader)
    for i, row in enumerate(rows, start=2):
        if row["group"] not in STYLE:
            raise HumaError(f"{path}:{i}: group must be one of {sorted(STYLE)}, got {row['group']!r}")
        try:
            for key in ("SR", "SPL", "PSC", "H-Coll"):
                row[key] = float(row[key])
        except ValueError:
            raise HumaError(f"{path}:{i}: {key} must be a number, got {row[key]!r}") from None
    return rows


def plot(rows: list[dict], out: Path) -> Path:
    from huma.bench.plots import save_figure  # sets the Agg backend before pyplot loads
    import matplotlib.pyplot as plt

    astar = next((r for r in rows if r["name"] == "astar"), None)
    if astar is None:
        raise HumaError("no row named 'astar': the target corner needs A*'s point")
    fig, ax = plt.subplots(figsize=(7.5, 5.2))
    ax.fill_between([astar["PSC"], 96.0], astar["SR"], 80.0, color="C2", alpha=0.08, lw=0,
                    label="SR above and PSC at least A*'s")
    ax.axhline(astar["SR"], color="k", lw=0.7, ls="--")
    ax.axvline(astar["PSC"], color="k", lw=0.7, ls="--")
    for group, (colour, marker) in STYLE.items():
        pts = [r for r in rows if r["group"] == group]
        ax.scatter([r["PSC"] for r in pts], [r["SR"] for r in pts], c=colour, marker=marker,
                   s=70 if group == "baseline" else 24, label=f"{group} ({len(pts)})", zorder=3)
    for r in rows:
        if r["name"] in LABELLED or r["group"] == "baseline":
            ax.annotate(r["name"], (r["PSC"], r["SR"]), fontsize=7, xytext=(4, 3), textcoords="offset points")
    ax.set_xlim(82.0, 96.0)
    ax.set_ylim(0.0, 80.0)
    ax.set_xlabel("PSC (%)")
    ax.set_ylabel("SR (%)")
    ax.set_title("Selection set (300 episodes, argmax unless 'escape'): every student against A*", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")
    return save_figure(fig, out)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--points", type=Path, default=HERE / "student_curve.csv")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    try:
        print(f"wrote {plot(read_points(args.points), args.out)}")
    except (HumaError, OSError) as e:
        raise SystemExit(f"student_curve: {e}") from None


if __name__ == "__main__":
    main()
