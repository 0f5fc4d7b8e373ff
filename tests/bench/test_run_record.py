"""Results folders: a run resumes only with the settings it recorded, one writer at a time, whole rows only."""

import fcntl
import gzip
import json

import pytest

from huma.bench import run_record
from huma.bench.runner import PolicySpec, evaluate, merge_results, read_rows
from huma.cli.main import main
from huma.errors import HumaError
from huma.sim.config import WorldConfig


def _eval(episode_file, out, *extra):
    return main(["eval", "--episodes", str(episode_file), "--out", str(out), "--max-steps", "40", *extra])


def _rows(out):
    return [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]


@pytest.fixture
def astar_run(room_set, tmp_path):
    _, episodes = room_set
    out = tmp_path / "run"
    assert _eval(episodes, out, "--policy", "astar") == 0
    return episodes, out


@pytest.mark.parametrize("change, named", [(("--policy", "orca"), "policy: 'astar' -> 'orca'"),
                                           (("--policy", "astar", "--humans", "0"), "humans: None -> 0"),
                                           (("--policy", "astar", "--crowd", "static"), "world.crowd.model"),
                                           (("--policy", "astar", "--seed", "3"), "seed: 0 -> 3")])
def test_other_settings_are_refused_naming_what_differs(astar_run, capsys, change, named):
    episodes, out = astar_run
    before = (out / "episodes.jsonl").read_bytes()
    capsys.readouterr()
    assert _eval(episodes, out, *change) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and named in err and "--force-new" in err
    assert (out / "episodes.jsonl").read_bytes() == before


def test_same_settings_resume_and_force_new_restarts(astar_run):
    episodes, out = astar_run
    rows, record = _rows(out), (out / "run.json").read_text()
    assert {r["method"] for r in rows} == {"astar"} and len(rows) == 3
    assert json.loads(record)["policy"] == "astar" and json.loads(record)["world"]["max_steps"] == 40
    assert _eval(episodes, out, "--policy", "astar") == 0
    assert _rows(out) == rows and (out / "run.json").read_text() == record
    assert _eval(episodes, out, "--policy", "orca", "--force-new") == 0
    assert [r["method"] for r in _rows(out)] == ["orca"] * 3
    assert json.loads((out / "run.json").read_text())["policy"] == "orca"


def test_a_larger_limit_extends_the_run_but_changed_episodes_are_refused(room_set, tmp_path):
    _, episodes = room_set
    out = tmp_path / "grow"
    assert _eval(episodes, out, "--policy", "astar", "--limit", "1") == 0
    assert _eval(episodes, out, "--policy", "astar") == 0
    assert len(_rows(out)) == 3
    doc = json.loads(gzip.decompress(episodes.read_bytes()))
    doc["episodes"][0]["goals"][0]["position"][0] += 0.5
    episodes.write_bytes(gzip.compress(json.dumps(doc).encode()))
    with pytest.raises(HumaError, match="episodes: 1 of the stored ones differ"):
        main(["--debug", "eval", "--episodes", str(episodes), "--out", str(out), "--max-steps", "40", "--policy",
              "astar"])


def test_a_second_writer_is_refused_at_once(astar_run, capsys):
    episodes, out = astar_run
    with open(out / run_record.LOCK_FILE, "a") as holder:
        fcntl.flock(holder.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)  # another evaluation is writing
        capsys.readouterr()
        assert _eval(episodes, out, "--policy", "astar") == 2
    err = capsys.readouterr().err
    assert "another huma run is writing to this folder" in err and len(err.strip().splitlines()) == 1
    assert _eval(episodes, out, "--policy", "astar") == 0  # the lock went with its holder


def test_a_folder_from_before_records_is_checked_by_its_rows(astar_run, capsys):
    episodes, out = astar_run
    (out / "run.json").unlink()
    assert _eval(episodes, out, "--policy", "orca") == 2
    assert "rows of another method" in capsys.readouterr().err
    assert _eval(episodes, out, "--policy", "astar") == 0  # adopted
    assert json.loads((out / "run.json").read_text())["policy"] == "astar"


def test_a_torn_tail_is_never_a_row_and_a_row_without_an_id_is_named(tmp_path):
    path = tmp_path / "episodes.jsonl"
    path.write_text('{"episode_id": "a", "steps": 3}\n{"episode_id": "b"}')  # killed before the newline
    assert [r["episode_id"] for r in read_rows(path)] == ["a"]
    path.write_text('{"episode_id": "a"}\n{"steps": 3}\n')
    with pytest.raises(HumaError, match=r"episodes.jsonl: line 2 is not a results row"):
        read_rows(path)


def test_run_json_is_replaced_whole(astar_run):
    _, out = astar_run
    assert sorted(p.name for p in out.iterdir()) == ["episodes.jsonl", "run.json", "run.lock"]  # no temporary left
    (out / "run.json").write_text("{not json")
    with pytest.raises(HumaError, match="run.json: not a run record"):
        run_record.read_record(out)


def test_shards_with_other_settings_do_not_merge(room_set, tmp_path):
    from huma.sim.sets import load_episode_set

    episodes = load_episode_set(str(room_set[1]))
    for name, seed in (("a", 0), ("b", 1)):
        evaluate(PolicySpec("astar"), episodes[:1], WorldConfig(max_steps=20), tmp_path / name, seed=seed,
                 progress=False)
    with pytest.raises(HumaError, match="the shards were run with different settings"):
        merge_results([tmp_path / "a", tmp_path / "b"], tmp_path / "joined")


def test_a_bench_folder_from_before_records_is_adopted_whatever_the_label(room_set, tmp_path):
    from huma.sim.sets import load_episode_set

    episodes, out = load_episode_set(str(room_set[1]))[:1], tmp_path / "bench-run"
    evaluate(PolicySpec("astar", label="astar"), episodes, WorldConfig(max_steps=20), out, progress=False)
    (out / "run.json").unlink()
    rows = evaluate(PolicySpec("astar", label="the same recipe, another table's label"), episodes,
                    WorldConfig(max_steps=20), out, progress=False)
    assert [r["method"] for r in rows] == ["astar"] and (out / "run.json").exists()
