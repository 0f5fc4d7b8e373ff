"""Learning curves from a run directory's ``metrics.csv`` (and its ``bc/`` warm-start phase)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from huma.errors import HumaError

PANELS = (("reward", "episode return"), ("success", "SR"), ("psc", "PSC"), ("human_collision", "H-Coll"))


def read_metrics(path: Path) -> list[dict[str, float]]:
    with path.open() as f:
        return [{k: float(v) for k, v in row.items() if v not in ("", None)} for row in csv.DictReader(f)]


def _phase_name(run_dir: Path) -> str:
    """'BC (DAgger)' / 'BC' / 'PPO', from the run's saved config (a ``bc`` folder is a BC phase)."""
    try:
        cfg = json.loads((run_dir / "config.json").read_text())
    except (OSError, ValueError):
        cfg = {"algorithm": "bc" if run_dir.name == "bc" else "ppo"}
    if cfg.get("algorithm") == "bc":
        return "BC (DAgger)" if cfg.get("bc", {}).get("dagger") else "BC"
    return "PPO"


def plot_run(run_dir: str | Path, out: str | Path, title: str | None = None) -> Path:
    """Plot return, SR, PSC and H-Coll (training-episode window means) against env steps.

    A BC warm start in ``run_dir/bc`` is drawn first; the PPO phase continues its step axis.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    phases = [(_phase_name(run_dir / sub), run_dir / sub / "metrics.csv") for sub in ("bc", ".")]
    phases = [(name, p) for name, p in phases if p.is_file()]
    if not phases:
        raise HumaError(f"{run_dir}: no metrics.csv (expected a 'huma train rl' run directory)")
    fig, axes = plt.subplots(1, len(PANELS), figsize=(4 * len(PANELS), 3.2))
    offset = 0.0
    for name, path in phases:
        rows = read_metrics(path)
        if not rows:
            continue
        steps = [offset + r["env_steps"] for r in rows]
        for ax, (key, label) in zip(axes, PANELS):
            ax.plot(steps, [r.get(key, float("nan")) for r in rows], label=name)
            ax.set_title(label)
            ax.set_xlabel("env steps")
        offset = steps[-1]
    axes[0].legend()
    fig.suptitle(title or f"{run_dir.name}: means over the last training episodes")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
