"""``huma compare``: paired bootstrap intervals of metric differences between two eval runs."""

import json

import numpy as np
import pytest

from huma.bench.compare import outcome_transitions, pair_rows, paired_differences, read_run
from huma.cli.main import main
from huma.errors import HumaError


def rows(success, psc, prefix="e", per_scene=5, steps=None):
    steps = steps or [50] * len(success)
    return [{"scene_id": f"s{i // per_scene}", "episode_id": f"{prefix}{i}", "success": s, "spl": 0.8 * s, "psc": p,
             "human_collision": 1 - s, "steps": n, "method": "m"}
            for i, (s, p, n) in enumerate(zip(success, psc, steps))]


def by_metric(table):
    return {r["metric"]: r for r in table}


def test_identical_runs_differ_by_exactly_zero():
    a = rows([1, 0, 1, 1], [0.9, 0.7, 1.0, 0.95])
    for r in paired_differences(a, a, samples=200):
        assert r["A − B"] == r["low"] == r["high"] == 0.0


def test_a_constant_shift_has_a_degenerate_interval_at_the_shift():
    rng = np.random.default_rng(0)
    psc = rng.uniform(0.6, 1.0, 50)
    t = by_metric(paired_differences(rows([1] * 50, psc), rows([1] * 50, psc - 0.02), samples=500))
    assert t["PSC"]["A − B"] == pytest.approx(2.0)
    assert t["PSC"]["low"] == pytest.approx(2.0) and t["PSC"]["high"] == pytest.approx(2.0)


def test_pairing_cancels_episode_difficulty():
    """The same small gain on episodes of very different difficulty is detected when paired."""
    rng = np.random.default_rng(1)
    hard = rng.uniform(0.5, 1.0, 300)
    gain = rng.normal(0.01, 0.01, 300)
    t = by_metric(paired_differences(rows([1] * 300, np.minimum(hard + gain, 1.0)), rows([1] * 300, hard)))
    assert 0 < t["PSC"]["low"] < t["PSC"]["A − B"] < t["PSC"]["high"] < 2.0
    assert t["PSC"]["share_above"] == 1.0
    assert t["SR"]["A − B"] == 0.0


def test_a_noisy_sr_difference_has_an_interval_spanning_zero():
    rng = np.random.default_rng(2)
    a, b = rng.random(100) < 0.45, rng.random(100) < 0.44
    t = by_metric(paired_differences(rows(a.astype(int), [1.0] * 100), rows(b.astype(int), [1.0] * 100)))
    assert t["SR"]["low"] < 0 < t["SR"]["high"]
    assert t["SR"]["A − B"] == pytest.approx(100 * (a.mean() - b.mean()))


def test_scene_resampling_widens_the_interval_when_a_layout_decides_the_difference():
    """A gain that comes from a few layouts is less certain than its per-episode spread says."""
    rng = np.random.default_rng(3)
    b = rng.uniform(0.6, 0.9, 200)
    a = b + np.where(np.arange(200) < 40, 0.05, 0.0)  # 4 of 20 layouts gain 5 points, the rest nothing
    ra, rb = rows([1] * 200, a, per_scene=10), rows([1] * 200, b, per_scene=10)
    width = {unit: by_metric(paired_differences(ra, rb, samples=2000, unit=unit))["PSC"] for unit in ("scene", "episode")}
    assert width["scene"]["A − B"] == width["episode"]["A − B"] == pytest.approx(1.0)
    span = {unit: t["high"] - t["low"] for unit, t in width.items()}
    assert span["scene"] > 1.5 * span["episode"]


def test_psc_where_both_succeed_counts_only_those_episodes():
    """A collision cut short (high PSC, few steps) must not enter the both-succeed row."""
    a = rows([1, 1, 0, 1], [0.90, 0.80, 1.00, 0.70])
    b = rows([1, 0, 1, 1], [0.80, 0.99, 0.60, 0.75])
    t = by_metric(paired_differences(a, b, samples=500, unit="episode"))
    both = t["PSC (both succeed)"]
    assert both["episodes"] == 2
    assert both["A"] == pytest.approx(80.0) and both["B"] == pytest.approx(77.5)
    assert both["A − B"] == pytest.approx(2.5)
    assert both["low"] <= 2.5 <= both["high"] and -5.0 - 1e-9 <= both["low"] and both["high"] <= 10.0 + 1e-9
    assert t["PSC"]["A − B"] == pytest.approx(100 * (0.85 - 0.785))


def test_psc_where_both_succeed_is_empty_when_no_episode_is_shared_success():
    both = by_metric(paired_differences(rows([1, 0], [0.9, 0.8]), rows([0, 1], [0.7, 0.6]), samples=200))
    assert both["PSC (both succeed)"]["episodes"] == 0 and np.isnan(both["PSC (both succeed)"]["A − B"])


def test_outcome_transitions_split_the_psc_difference_exactly():
    """Both collide twice (A lasting longer among people), A succeeds where B collides once."""
    a = rows([0, 0, 1, 1, 1], [0.70, 0.80, 0.90, 0.95, 1.00], steps=[80, 60, 100, 40, 30])
    b = rows([0, 0, 0, 1, 1], [0.90, 0.90, 0.85, 0.90, 1.00], steps=[30, 40, 20, 35, 30])
    table = outcome_transitions(a, b)
    assert [(r["A ended"], r["B ended"], r["episodes"]) for r in table] == [
        ("success", "success", 2), ("human collision", "human collision", 2), ("success", "human collision", 1)]
    collide = table[1]
    assert collide["PSC A"] == pytest.approx(75.0) and collide["PSC B"] == pytest.approx(90.0)
    assert collide["steps A"] == pytest.approx(70.0) and collide["steps B"] == pytest.approx(35.0)
    assert collide["PSC share"] == pytest.approx(100 * (-0.2 - 0.1) / 5)
    overall = by_metric(paired_differences(a, b, samples=200))["PSC"]["A − B"]
    assert sum(r["PSC share"] for r in table) == pytest.approx(overall)


def test_pairing_keeps_only_shared_episodes_in_order():
    a = rows([1, 0, 1], [1.0, 0.5, 0.9])
    b = list(reversed(rows([0, 0], [0.2, 0.3])))
    pa, pb = pair_rows(a, b)
    assert [r["episode_id"] for r in pa] == [r["episode_id"] for r in pb] == ["e0", "e1"]
    with pytest.raises(HumaError, match="share no episode"):
        pair_rows(a, rows([1], [1.0], prefix="other"))


def test_bad_settings_and_missing_runs_get_one_line_errors(tmp_path):
    a = rows([1], [1.0])
    with pytest.raises(HumaError, match="--samples"):
        paired_differences(a, a, samples=10)
    with pytest.raises(HumaError, match="--level"):
        paired_differences(a, a, level=1.0)
    with pytest.raises(HumaError, match="--unit"):
        paired_differences(a, a, unit="layout")
    with pytest.raises(HumaError, match="no episode rows"):
        read_run(tmp_path)


def test_cli_compares_two_run_folders(tmp_path, capsys):
    for name, success in (("astar", [1, 0, 1, 1]), ("orca", [0, 0, 1, 1])):
        (tmp_path / name).mkdir()
        run = [dict(r, method=name) for r in rows(success, [0.9, 0.8, 1.0, 0.7])]
        (tmp_path / name / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in run))
    assert main(["compare", str(tmp_path / "astar"), str(tmp_path / "orca" / "episodes.jsonl"),
                 "--samples", "200"]) == 0
    out = capsys.readouterr().out
    assert "A = astar" in out and "B = orca" in out and "4 episodes on 1 scene, resampling scenes" in out and "95 % interval" in out
    assert "| SR | 4 | 75.00 | 50.00 | 25.00 |" in out
    assert "| PSC (both succeed) | 2 | 85.00 | 85.00 | 0.00 |" in out
    assert "| success | human collision | 1 | 90.00 | 90.00 | 50.00 | 50.00 | 0.00 |" in out
    assert main(["compare", str(tmp_path / "astar"), str(tmp_path / "nothing")]) == 2
    assert "no episode rows" in capsys.readouterr().err
