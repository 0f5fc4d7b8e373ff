"""Linear probes: how well can a policy's features tell where people are?

A student that imitates the teacher near people must first notice them. This fits a logistic
regression from three stages of the policy to four yes/no facts about the crowd, on shards
collected with ``aggregated_dagger.py collect --privileged``, and reports the held-out ROC AUC:

* stages: the raw depth image average-pooled to 8×8 (what a linear model gets for free), the
  depth encoder's output (the LSTM's visual input), and the LSTM's features (the actor's input);
* facts: someone within 1.5 m in any direction; someone in the camera's 90° view within 3 m, or
  within 1.5 m; someone behind the robot (more than 90° off the heading) within 2 m, which only
  memory can know.

If the encoder scores under the raw image, training has taught it to drop what makes a person
a person. Results and the command: docs/rl-experiments.md, "Does the student see people?".

    python experiments/people_probe.py --weights W --train runs/agg/q_a --test runs/agg/q_b --shards 25
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from safetensors.torch import load_file

from huma.rl.checkpoint import load_inference

STAGES = ("depth 8×8", "encoder output", "LSTM features")
FACTS = ("near 1.5 m", "in view, 3 m", "in view, 1.5 m", "behind, 2 m")
HALF_FOV = math.radians(45)  # the default depth camera's 90° horizontal field of view


def probe_inputs(net, directory: str, shards: int) -> tuple[list[np.ndarray], np.ndarray]:
    """Per stage a (samples, dims) array, and the (samples, facts) booleans, from ``directory``."""
    stages, facts = [[] for _ in STAGES], []
    files = sorted(Path(directory).glob("shard*.safetensors"))[:shards]
    for f in files:
        s = load_file(str(f))
        if "human_future" not in s or s["masks"].shape[0] != 128:
            continue  # not a --privileged collection, or a shorter last rollout
        n = s["masks"].numel()

        def flat(x: torch.Tensor, n: int = n) -> torch.Tensor:  # (T, B, ...) -> (T·B, ...), time-major
            return x.reshape(n, *x.shape[2:])

        depth = flat(s["depth"].float())
        with torch.no_grad():
            lstm = net.forward_sequence(depth, flat(s["pointgoal"]), flat(s["prev_actions"]), flat(s["masks"]),
                                        s["hidden0"]).features
            stages[1].append(net.encoder(depth).numpy())
        stages[0].append(F.avg_pool2d(depth.permute(0, 3, 1, 2), depth.shape[1] // 8).reshape(n, -1).numpy())
        stages[2].append(lstm.numpy())
        now = flat(s["human_future"])[:, :, 0, :]  # (N, 6, 2) robot frame, x ahead; -100 pads
        valid = now[..., 0] > -50.0
        dist, bearing = now.norm(dim=-1), torch.atan2(now[..., 1], now[..., 0]).abs()
        in_view = valid & (bearing < HALF_FOV)
        facts.append(torch.stack([flat(s["human_distance"]) < 1.5, (in_view & (dist < 3.0)).any(-1),
                                  (in_view & (dist < 1.5)).any(-1),
                                  (valid & (bearing > math.pi / 2) & (dist < 2.0)).any(-1)], -1).numpy())
    if not facts:
        sys.exit(f"{directory}: no full-length shards with human_future (collect with --privileged)")
    return [np.concatenate(x) for x in stages], np.concatenate(facts)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--weights", required=True, help="the RL policy's inference .safetensors")
    p.add_argument("--train", required=True, help="a --privileged shard directory to fit the probes on")
    p.add_argument("--test", required=True, help="another one to score them on")
    p.add_argument("--shards", type=int, default=25, help="shards read from each (2,048 samples each)")
    a = p.parse_args()
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.linear_model import LogisticRegression
    from sklearn.metrics import roc_auc_score
    from sklearn.preprocessing import StandardScaler

    torch.set_num_threads(2)
    net = load_inference(a.weights).eval()
    x_train, y_train = probe_inputs(net, a.train, a.shards)
    x_test, y_test = probe_inputs(net, a.test, a.shards)
    print(f"{len(y_train)} training and {len(y_test)} test samples; held-out ROC AUC (share of yes):")
    print("| stage | " + " | ".join(f"{f} ({y_test[:, k].mean():.2f})" for k, f in enumerate(FACTS)) + " |")
    print("|---|" + "---:|" * len(FACTS))
    warnings.filterwarnings("ignore", category=ConvergenceWarning)
    for name, xtr, xte in zip(STAGES, x_train, x_test):
        scale = StandardScaler().fit(xtr)
        aucs = []
        for k in range(len(FACTS)):
            clf = LogisticRegression(max_iter=500).fit(scale.transform(xtr), y_train[:, k])
            aucs.append(roc_auc_score(y_test[:, k], clf.predict_proba(scale.transform(xte))[:, 1]))
        print(f"| {name} | " + " | ".join(f"{v:.3f}" for v in aucs) + " |")


if __name__ == "__main__":
    main()
