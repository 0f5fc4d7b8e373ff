"""Weight-space averaging of policies fine-tuned from one another (``huma rl soup``).

Two networks of the same lineage, one fine-tuned from the other (the shipped weights and a
DAgger student grown from them, docs/rl-experiments.md), usually sit in one basin of the loss, so the
points on the line between them are working policies too. Averaging their weights,

    θ = Σ_i c_i · θ_i,   c_i ≥ 0,   Σ_i c_i = 1,

is "robust fine-tuning" by weight-space ensembling (WiSE-FT, Wortsman et al., 2022) for two
networks and a "model soup" for more. It costs no training, and the result is one ordinary
``small`` network: the same inference cost, the same checkpoint format. For networks trained
from different initialisations the average is meaningless, and nothing here can detect that,
so the command is for one lineage only (docs/rl-experiments.md says which checkpoints qualify).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import torch

from huma.rl.net import PointNavNet
from huma.rl.checkpoint import CheckpointError, load_inference, save_inference


def normalised_coefficients(coefficients: Sequence[float] | None, n: int) -> list[float]:
    """``coefficients`` scaled to sum to 1 (uniform when None), with a clear error for bad ones."""
    if coefficients is None:
        return [1.0 / n] * n
    if len(coefficients) != n:
        raise CheckpointError(f"--coefficients: got {len(coefficients)} values for {n} checkpoints")
    if any(not (math.isfinite(c) and c >= 0) for c in coefficients) or sum(coefficients) <= 0:
        raise CheckpointError(f"--coefficients: expected finite values >= 0 with a positive sum, got {list(coefficients)}")
    total = float(sum(coefficients))
    return [float(c) / total for c in coefficients]


def average_networks(paths: Sequence[str | Path], coefficients: Sequence[float] | None = None) -> PointNavNet:
    """The network whose every weight is the ``coefficients``-weighted mean of the checkpoints' weights.

    All checkpoints must share one network config; the first one's is used, and a checkpoint of
    another architecture fails in :func:`load_inference` with the mismatched keys named.
    """
    if len(paths) < 2:
        raise CheckpointError(f"soup: need at least two checkpoints, got {len(paths)}")
    weights = normalised_coefficients(coefficients, len(paths))
    first = load_inference(paths[0])
    nets = [first] + [load_inference(p, expected=first.cfg) for p in paths[1:]]
    states = [net.state_dict() for net in nets]
    merged = {key: sum(c * state[key].double() for c, state in zip(weights, states)).to(value.dtype)
              for key, value in states[0].items()}
    out = PointNavNet(first.cfg)
    out.load_state_dict(merged, strict=True)
    return out.eval()


@torch.no_grad()
def soup_file(paths: Sequence[str | Path], output: str | Path,
              coefficients: Sequence[float] | None = None) -> tuple[Path, list[float]]:
    """Write the averaged network as an inference checkpoint whose metadata records the recipe;
    returns its path and the coefficients used (scaled to sum to 1)."""
    weights = normalised_coefficients(coefficients, len(paths))
    net = average_networks(paths, weights)
    recipe = {"soup": [{"checkpoint": str(p), "coefficient": c} for p, c in zip(paths, weights)]}
    return save_inference(output, net, extra=recipe), weights
