"""``huma demo``: the main job prints both methods and never reprints old results."""

import json

import pytest

from huma.cli.main import main
from huma.sim.episodes import save_episodes


def test_demo_runs_afresh_over_results_left_by_an_older_run(tmp_path, capsys):
    pytest.importorskip("transformers", reason="the demo's hybrid runs the shipped reasoner ([vlm] extra)")
    from huma.sim.sets import load_episode_set

    one = tmp_path / "one.json.gz"
    save_episodes(load_episode_set("smoke")[3:4], one)
    out = tmp_path / "demo"
    stale = out / "rl" / "episodes.jsonl"
    stale.parent.mkdir(parents=True)
    episode_id = load_episode_set("smoke")[3].episode_id
    stale.write_text(json.dumps({"episode_id": episode_id, "success": True, "spl": 1.0, "psc": 1.0,
                                 "human_collision": False, "steps": 1, "wall_s": 0.0, "method": "rl"}) + "\n")
    assert main(["demo", "--out", str(out), "--episodes", str(one), "--no-video"]) == 0
    printed = capsys.readouterr().out
    assert "| huma | 1 |" in printed and "| rl | 1 |" in printed
    (row,) = [json.loads(line) for line in stale.read_text().splitlines()]
    assert row["steps"] > 1  # the episode was run again, not read back
