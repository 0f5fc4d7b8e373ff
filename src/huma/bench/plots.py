"""The benchmark's figures (matplotlib, PNG): the θ trade-off, SR by timing mode, the latency sweep."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def save_figure(fig, path: Path, dpi: int = 120) -> Path:
    """Lay the figure out, write it as a PNG (creating the folder) and free it."""
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def plot_theta(rows: list[dict], path: Path) -> Path:
    """SR and H-Coll against the share of VLM-controlled steps, one point per θ."""
    fig, ax = plt.subplots(figsize=(5.0, 3.6), dpi=120)
    share = [r.get("VLM steps %") or 0.0 for r in rows]
    for key, marker in (("SR", "o-"), ("H-Coll", "s--")):
        ax.plot(share, [r[key] for r in rows], marker, label=key)
    for r, x in zip(rows, share):
        ax.annotate(f"θ={r['θ']}", (x, r["SR"]), textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.set_xlabel("steps under VLM control (%)")
    ax.set_ylabel("%")
    ax.set_title("PSC_W threshold θ")
    ax.grid(alpha=0.3)
    ax.legend()
    return save_figure(fig, path)


def plot_timing(rows: list[dict], path: Path) -> Path:
    """SR (bars) and H-Coll (dots) for each timing mode and latency."""
    fig, ax = plt.subplots(figsize=(6.0, 3.6), dpi=120)
    labels = [r["timing"] if r["latency"] == "–" else f"{r['timing']}\n{r['latency']}" for r in rows]
    xs = range(len(rows))
    ax.bar(xs, [r["SR"] for r in rows], color="#4c72b0", label="SR")
    ax.plot(xs, [r["H-Coll"] for r in rows], "o", color="#c44e52", label="H-Coll")
    ax.set_xticks(list(xs), labels, fontsize=6)
    ax.set_ylabel("%")
    ax.set_title("Time mode during VLM inference")
    ax.legend()
    return save_figure(fig, path)


def plot_latency(rows: list[dict], path: Path) -> Path:
    """SR and H-Coll against latency, one line per timing mode (freeze flat), one column per reasoner."""
    reasoners = list(dict.fromkeys(r["reasoner"] for r in rows))
    fig, axes = plt.subplots(2, len(reasoners), figsize=(4.2 * len(reasoners), 5.4), dpi=120, squeeze=False)
    for col, reasoner in enumerate(reasoners):
        mine = [r for r in rows if r["reasoner"] == reasoner]
        sweep = sorted({float(r["latency s"]) for r in mine if r["latency s"] != "–"})
        for row, metric in enumerate(("SR", "H-Coll")):
            ax = axes[row][col]
            for mode in dict.fromkeys(r["timing"] for r in mine):
                points = [r for r in mine if r["timing"] == mode and r.get(metric) is not None]
                if mode == "freeze" and points and sweep:
                    ax.plot([sweep[0], sweep[-1]], [points[0][metric]] * 2, "k--", label="freeze")
                    continue
                points.sort(key=lambda r: float(r["latency s"]))
                ax.plot([float(r["latency s"]) for r in points], [r[metric] for r in points], "o-", label=mode)
            ax.set_title(f"{metric}, {reasoner} reasoner", fontsize=9)
            ax.set_xlabel("latency (s)")
            ax.set_ylabel("%")
            ax.grid(alpha=0.3)
        axes[0][col].legend(fontsize=7)
    return save_figure(fig, path)
