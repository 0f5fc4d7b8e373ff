import json
import os

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from huma.cli.main import main
from huma.sim.config import WorldConfig
from huma.sim.mapio import write_ros_map
from huma.sim.render import DepthCamera
from huma.sim.vector import BatchedEnv
from tests.conftest import box_room


@pytest.fixture
def map_episodes(tmp_path):
    yaml_path = write_ros_map(box_room(10.0, 8.0), tmp_path / "room.yaml")
    rc = main(["episodes", "generate", "--map", str(yaml_path), "--num", "3", "--seed", "1",
               "--humans", "2", "--out", str(tmp_path / "eps.json.gz")])
    assert rc == 0
    return tmp_path / "eps.json.gz"


def test_check_env(map_episodes):
    from huma.sim.sets import load_episode_set

    env = gym.make("huma/SocialNav-v0", episodes=load_episode_set(str(map_episodes)),
                   config=WorldConfig(camera=DepthCamera(32, 32))).unwrapped
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert obs["depth"].shape == (32, 32, 1) and 0 <= obs["depth"].min() <= obs["depth"].max() <= 1
    assert info["human_future"].shape == (6, 5, 2)


def test_batched_env_auto_resets(map_episodes):
    from huma.sim.sets import load_episode_set

    env = BatchedEnv(2, load_episode_set(str(map_episodes)), WorldConfig(camera=DepthCamera(16, 16), max_steps=5))
    obs, _ = env.reset()
    assert obs["depth"].shape == (2, 16, 16, 1) and obs["pointgoal"].shape == (2, 2)
    finished = 0
    for _ in range(6):
        obs, rew, done, infos = env.step(np.array([2, 3]))
        finished += sum("episode" in i for i in infos)
    assert finished == 2 and rew.dtype == np.float32


def test_eval_end_to_end_and_resume(map_episodes, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["eval", "--policy", "astar", "--episodes", str(map_episodes), "--out", str(out)]) == 0
    rows = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert len(rows) == 3
    for key in ("episode_id", "success", "spl", "psc", "human_collision", "steps", "path_length"):
        assert key in rows[0]
    assert "| astar | 3 |" in capsys.readouterr().out
    # a re-run resumes: nothing is redone
    assert main(["eval", "--policy", "astar", "--episodes", str(map_episodes), "--out", str(out)]) == 0
    assert len((out / "episodes.jsonl").read_text().splitlines()) == 3


@pytest.mark.parametrize("argv, message", [
    (["eval", "--episodes", "nope.json.gz", "--out", "x"], "no such episode file"),
    (["eval", "--episodes", "smoke", "--out", "x", "--workers", "0"], "--workers"),
    (["eval", "--episodes", "smoke", "--out", "x", "--shard", "3/2"], "--shard"),
    (["eval", "--episodes", "smoke", "--out", "x", "--policy", "huma", "--escape-stuck"], "--policy rl only"),
    (["eval", "--episodes", "smoke", "--out", "x", "--policy", "astar", "--no-escape-stuck"], "--policy rl only"),
    (["eval", "--episodes", "smoke", "--out", "x", "--policy", "huma", "--stuck-steps", "soon"], "--stuck-steps"),
    (["episodes", "generate", "--num", "3", "--out", "x.json.gz"], "say where episodes come from"),
    (["episodes", "generate", "--map", "missing.yaml", "--num", "3", "--out", "x.json.gz"], "does not exist"),
])
def test_cli_bad_arguments_exit_2_with_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_cli_unknown_policy_is_argparse_error():
    with pytest.raises(SystemExit) as exc:
        main(["eval", "--policy", "magic", "--out", "x"])
    assert exc.value.code == 2


def test_off_map_episode_is_one_line_before_running(map_episodes, tmp_path, capsys):
    import gzip

    data = json.loads(gzip.open(map_episodes).read())
    data["episodes"][1]["start_position"] = [50.0, 0.0, -50.0]
    bad = tmp_path / "bad.json.gz"
    bad.write_bytes(gzip.compress(json.dumps(data).encode()))
    out = tmp_path / "badrun"
    assert main(["eval", "--policy", "astar", "--episodes", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "start_position" in err and "navigable" in err
    assert not (out / "episodes.jsonl").exists() or not (out / "episodes.jsonl").read_text()


def test_humans_override_adds_people_deterministically(map_episodes):
    from huma.sim.sets import load_episode_set

    a = load_episode_set(str(map_episodes), humans=4)
    b = load_episode_set(str(map_episodes), humans=4)
    assert all(e.human_num == 4 for e in a)
    assert [e.humans for e in a] == [e.humans for e in b]
    assert all(e.human_num == 0 for e in load_episode_set(str(map_episodes), humans=0))


def test_process_batched_env_matches_in_process(map_episodes):
    from huma.sim.sets import load_episode_set
    from huma.sim.vector import ProcessBatchedEnv

    eps = load_episode_set(str(map_episodes))
    cfg = WorldConfig(camera=DepthCamera(16, 16), max_steps=4)
    local = BatchedEnv(3, eps, cfg)
    remote = ProcessBatchedEnv(3, eps, cfg, workers=2)
    try:
        a, _ = local.reset()
        b, _ = remote.reset()
        assert all(np.array_equal(a[k], b[k]) for k in a)
        for t in range(6):
            acts = np.array([1, 2, 3]) if t % 2 else np.array([3, 1, 1])
            oa, ra, da, _ = local.step(acts)
            ob, rb, db, _ = remote.step(acts)
            assert all(np.array_equal(oa[k], ob[k]) for k in oa)
            assert np.array_equal(ra, rb) and np.array_equal(da, db)
    finally:
        remote.close()
    assert not os.path.exists(remote._dir)  # the shared-memory arrays are gone


def test_process_batched_env_reports_a_dead_worker(map_episodes):
    from huma.sim.sets import load_episode_set
    from huma.sim.vector import ProcessBatchedEnv

    eps = load_episode_set(str(map_episodes))
    remote = ProcessBatchedEnv(2, eps, WorldConfig(camera=DepthCamera(16, 16)), workers=2)
    try:
        remote.reset()
        remote.procs[0].kill()
        remote.procs[0].join(timeout=5)
        with pytest.raises(RuntimeError, match="worker 1 died"):
            remote.step(np.array([1, 1]))
    finally:
        remote.close()


def test_resume_after_a_torn_last_line(map_episodes, tmp_path):
    out = tmp_path / "torn"
    assert main(["eval", "--policy", "astar", "--episodes", str(map_episodes), "--out", str(out), "--limit", "2"]) == 0
    path = out / "episodes.jsonl"
    lines = path.read_text().splitlines()
    path.write_text(lines[0] + "\n" + lines[1][:20])  # killed while writing the second row
    assert main(["eval", "--policy", "astar", "--episodes", str(map_episodes), "--out", str(out)]) == 0
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    assert len(rows) == 3 and len({r["episode_id"] for r in rows}) == 3


def test_builtin_evaluation_sets_use_disjoint_layouts():
    """val chooses, test only reports: neither may share a layout with the other or with training."""
    from huma.sim.sets import BUILTIN_SETS, load_episode_set

    layouts = {name: {e.scene_id for e in load_episode_set(name)} for name in ("val", "test")}
    assert len(load_episode_set("test")) == 300 and len(layouts["test"]) == 30
    assert not layouts["val"] & layouts["test"]
    for name in ("val", "test"):
        assert min(BUILTIN_SETS[name][0]) >= 100000  # the training split's layouts are seeds 0-99 999
