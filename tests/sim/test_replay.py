"""Replayed pedestrians: reading, interpolation, the crowd, episode placement and statistics."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from huma.sim.config import CrowdConfig, StepConfig
from huma.errors import HumaError, InputError
from huma.sim.crowd.replay import ReplayCrowd, generate_replay_episodes, main_flow
from huma.sim.episodes import read_episode_file, save_episodes
from huma.sim.pedestrians import crowd_statistics, read_tracks, simplify
from huma.sim.scenes import load_scene

SHARED = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "pedestrians"


def write_tracks(path: Path, rows) -> Path:
    path.write_text("".join(f"{f}\t{p}\t{x}\t{y}\n" for f, p, x, y in rows))
    return path


def street(tmp_path: Path) -> Path:
    """Two-way traffic along x at 1.25 m/s (0.5 m per 10-frame sample), plus one late walker."""
    rows = []
    for k in range(60):
        rows.append((10 * k, 1, -6.0 + 0.5 * k, 1.0))
        rows.append((10 * k, 2, 24.0 - 0.5 * k, -1.0))
    for k in range(30, 60):
        rows.append((10 * k, 3, 0.5 * (k - 30), 0.0))
    return write_tracks(tmp_path / "street.txt", sorted(rows))


def test_reader_clock_and_linear_interpolation(tmp_path):
    tracks = read_tracks(street(tmp_path))
    assert tracks.frame_step == 10 and tracks.sample_period == 0.4
    first = tracks.by_pid()[1]
    pos, vel = first.sample(0.5)  # between samples 1 (0.4 s) and 2 (0.8 s)
    np.testing.assert_allclose(pos, [-6.0 + 0.5 * 0.5 / 0.4, 1.0])
    np.testing.assert_allclose(vel, [1.25, 0.0])
    assert tracks.by_pid()[3].start == pytest.approx(12.0)


def test_known_eth_sample_period(tmp_path):
    """biwi_eth's 10-frame step is 10/6 x 0.4 s (the file was interpolated from 6-frame annotations)."""
    path = write_tracks(tmp_path / "biwi_eth.txt", [(0, 1, 0.0, 0.0), (10, 1, 1.0, 0.0)])
    assert read_tracks(path).sample_period == pytest.approx(0.4 * 10 / 6)


def test_gap_splits_track(tmp_path):
    path = write_tracks(tmp_path / "gap.txt", [(0, 7, 0, 0), (10, 7, 1, 0), (100, 7, 5, 0), (110, 7, 6, 0)])
    tracks = read_tracks(path)
    assert sorted(t.pid for t in tracks.tracks) == [7, 100007]
    assert not tracks.tracks[0].present(2.0)


@pytest.mark.parametrize("line", ["10\t1\t2.0", "10\t1\tabc\t2", "10 1 nan 2"])
def test_malformed_line_names_file_and_line(tmp_path, line):
    path = tmp_path / "bad.txt"
    path.write_text("0\t1\t0\t0\n" + line + "\n")
    with pytest.raises(InputError, match=r"bad\.txt: line 2"):
        read_tracks(path)


def test_duplicate_observation_is_an_error(tmp_path):
    path = write_tracks(tmp_path / "dup.txt", [(0, 1, 0, 0), (0, 1, 1, 1)])
    with pytest.raises(InputError, match="twice in frame 0"):
        read_tracks(path)


def test_simplify_keeps_corners():
    pts = np.array([[0, 0], [1, 0.01], [2, 0], [2, 1], [2, 2]], dtype=float)
    assert simplify(pts, 0.1).tolist() == [0, 2, 4]


def test_main_flow_is_sign_free():
    v = np.array([[1.2, 0.1], [-1.3, -0.05], [1.0, 0.0], [0.0, 0.1]])
    u = main_flow(v)
    assert abs(u[0]) > 0.99


def test_episodes_cross_the_flow_and_replay_exactly(tmp_path):
    street(tmp_path)
    out = tmp_path / "crowd-real.json.gz"
    episodes = generate_replay_episodes(tmp_path / "street.txt", 3, seed=1, out_path=out)
    save_episodes(episodes, out)
    loaded = read_episode_file(out)
    assert [e.episode_id for e in loaded] == ["street/000", "street/001", "street/002"]
    for ep in loaded:
        delta = np.subtract(ep.goal_position, ep.start_position)
        assert abs(delta[0]) < 1e-6 and abs(delta[1]) >= 4.0 - 1e-6  # across the x-flow, >= 4 m
        assert ep.extra["crowd"] == "replay" and ep.human_num == len(ep.extra["replay_ids"]) >= 1
    ep = loaded[0]
    scene = load_scene(ep.scene_id)  # the written map, found relative to the episode file
    assert scene.is_navigable(ep.start_position) and scene.is_navigable(ep.goal_position)

    crowd = ReplayCrowd(CrowdConfig(model="replay"), StepConfig(dt=0.25))
    crowd.reset(scene, list(ep.humans), np.random.default_rng(0), episode=ep)
    tracks = read_tracks(tmp_path / "street.txt")
    t = ep.extra["replay_start_time"]
    for _ in range(8):
        crowd.step(0.25, np.zeros(2), np.zeros(2))
        t += 0.25
        ids, pos, vel = tracks.state_at(t, [p for p in ep.extra["replay_ids"]])
        np.testing.assert_allclose(crowd.positions, pos)
        np.testing.assert_allclose(crowd.velocities, vel)
    path = crowd.future_path(0)
    np.testing.assert_allclose(path[0], crowd.positions[0])
    assert len(path) >= 2  # the end of the recorded track lies ahead


def test_humans_override_keeps_first_people(tmp_path):
    street(tmp_path)
    ep = generate_replay_episodes(tmp_path / "street.txt", 1, 0, tmp_path / "e.json.gz")[0]
    ep = ep.with_humans(1)
    crowd = ReplayCrowd(CrowdConfig(model="replay", pedestrians=str(tmp_path)), StepConfig())
    crowd.episode = ep  # the attribute form of handing over the episode
    crowd.reset(load_scene(str(tmp_path / "e_scenes" / "street.yaml")), list(ep.humans), np.random.default_rng(0))
    assert len(crowd.positions) <= 1


def test_changed_track_file_is_detected(tmp_path):
    path = street(tmp_path)
    ep = generate_replay_episodes(path, 1, 0, tmp_path / "e.json.gz")[0]
    path.write_text(path.read_text() + "600\t1\t24.0\t1.0\n")
    from huma.sim.pedestrians import load_tracks

    load_tracks.cache_clear()
    crowd = ReplayCrowd(CrowdConfig(model="replay", pedestrians=str(path)), StepConfig())
    with pytest.raises(HumaError, match="changed since"):
        crowd.reset(load_scene(str(tmp_path / "e_scenes" / "street.yaml")), list(ep.humans),
                    np.random.default_rng(0), episode=ep)


def test_reset_without_replay_episode_is_a_clear_error():
    crowd = ReplayCrowd(CrowdConfig(model="replay"), StepConfig())
    with pytest.raises(HumaError, match="needs a replay episode"):
        crowd.reset(None, [], np.random.default_rng(0))


def test_statistics_of_a_synthetic_street(tmp_path):
    stats = crowd_statistics(read_tracks(street(tmp_path)))
    assert stats["speed"]["p50"] == pytest.approx(1.25)
    assert stats["standing_share"] == 0.0
    assert stats["person_min"]["min"] == pytest.approx(1.0, abs=0.05)  # walker 3 passes 1 m from 1


@pytest.mark.skipif(not SHARED.is_dir(), reason="../shared/data/pedestrians (real ETH/UCY tracks) is absent")
def test_real_tracks_read_and_walk_at_human_speeds():
    for path in sorted(SHARED.glob("*.txt")):
        speeds = [tr.mean_speed for tr in read_tracks(path).tracks if tr.mean_speed > 0.2]
        assert 0.5 < float(np.median(speeds)) < 1.8, path.name  # biwi_eth too, thanks to its 0.667 s step


def test_stats_command_prints_the_table(tmp_path, capsys):
    import argparse
    import json

    from huma.cli.pedestrians import register

    street(tmp_path)
    parser = argparse.ArgumentParser(prog="huma")
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["pedestrians", "stats", str(tmp_path), "--json", str(tmp_path / "s.json")])
    assert args.func(args) == 0
    assert "| street.txt | 3 | 1.25/1.25/1.25 |" in capsys.readouterr().out
    assert json.loads((tmp_path / "s.json").read_text())[0]["speed"]["p50"] == pytest.approx(1.25)


def test_one_far_off_position_is_refused_instead_of_a_huge_scene(tmp_path):
    from huma.errors import HumaError, InputError
    from huma.sim.crowd.replay import open_scene

    walker = [(10 * k, 1, 0.5 * k, 1.0) for k in range(20)]
    jump = write_tracks(tmp_path / "jump.txt", walker + [(200, 1, 800.0, 1.0)])
    with pytest.raises(InputError, match=r"jump.txt: moves pedestrian 1 790.5 m between frames 190 and 200"):
        read_tracks(jump)
    lone = read_tracks(write_tracks(tmp_path / "lone.txt", sorted(walker + [(100, 2, 800.0, 0.0)])))  # one far sample
    with pytest.raises(HumaError, match=r"lone.txt: the tracks span 800 x 1 m .* more than the 200 m"):
        open_scene(lone)
