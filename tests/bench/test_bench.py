"""``huma bench`` end to end on a tiny room set: every table, resume, shards and bad input."""

import json
from pathlib import Path

import pytest

from huma.bench.paper import Run, subsample
from huma.bench.runner import PolicySpec
from huma.cli.main import main
from tests.plan_server import serve_plans

TABLES = ("main", "theta", "timing", "modality", "plan_length", "trigger")


def bench(out, room_set, *extra):
    return main(["bench", "--quick", "--set", str(room_set[1]), "--no-maps", "--fast-policy", "astar",
                 "--reasoner", "teacher", "--limit", "2", "--max-steps", "60", "--out", str(out), *extra])


@pytest.fixture
def vlm_server():
    """A real OpenAI-compatible HTTP server on 127.0.0.1 that always answers a fixed 8-action plan."""
    server = serve_plans("[LEFT] [FORWARD] " * 4)
    yield f"http://127.0.0.1:{server.server_address[1]}/v1"
    server.shutdown()
    server.server_close()


def test_quick_bench_writes_every_table_and_plot(room_set, tmp_path, capsys, vlm_server):
    out = tmp_path / "results"
    assert bench(out, room_set, "--reasoner", "openai", "--base-url", vlm_server, "--model", "fake") == 0
    for name in TABLES:
        md = (out / "tables" / f"{name}.md").read_text()
        assert md.startswith("|") and (out / "tables" / f"{name}.csv").exists()
    assert (out / "plots" / "theta.png").stat().st_size > 0 and (out / "plots" / "timing.png").exists()
    results = (out / "RESULTS.md").read_text()
    assert "Command: `huma" in results and "Machine:" in results
    main_md = (out / "tables" / "main.md").read_text()
    for method in ("astar", "orca", "vlm", "huma", "huma (teacher reasoner)", "teacher"):
        assert f"| {method} |" in main_md
    assert "| 0.90 |" in (out / "tables" / "theta.md").read_text()
    assert "| rgb_depth_arrow |" in (out / "tables" / "modality.md").read_text()
    row = json.loads(next((out / "runs" / "room").glob("huma-*/episodes.jsonl")).read_text().splitlines()[0])
    for key in ("vlm_calls", "vlm_step_share", "vlm_ms_per_call", "vlm_fallbacks"):
        assert key in row
    assert "Main table" in capsys.readouterr().out


def test_interrupted_bench_resumes_without_redoing_episodes(room_set, tmp_path):
    full, cut = tmp_path / "full", tmp_path / "cut"
    assert bench(full, room_set, "--tables", "main,theta") == 0
    assert bench(cut, room_set, "--tables", "main,theta") == 0
    # simulate a kill: drop the last finished episode of every run and tear the line before it
    files = sorted(cut.glob("runs/*/*/episodes.jsonl"))
    kept = {}
    for f in files:
        lines = f.read_text().splitlines()
        kept[f] = lines[0]
        f.write_text(lines[0] + "\n" + lines[1][: len(lines[1]) // 2])
    assert bench(cut, room_set, "--tables", "main,theta") == 0
    for f in files:
        lines = [json.loads(x) for x in f.read_text().splitlines() if x.startswith("{") and x.endswith("}")]
        assert len({r["episode_id"] for r in lines}) == 2
        assert json.dumps(lines[0]) == json.dumps(json.loads(kept[f]))  # the finished episode was not redone
    for name in ("main", "theta"):
        assert (cut / "tables" / f"{name}.csv").read_text() == (full / "tables" / f"{name}.csv").read_text()


def test_small_runs_side_by_side_give_the_serial_tables(room_set, tmp_path):
    """With --workers 2 the quick runs (too small for a pool each) run one per process."""
    serial, side = tmp_path / "serial", tmp_path / "side"
    assert bench(serial, room_set, "--tables", "main,theta") == 0
    assert bench(side, room_set, "--tables", "main,theta", "--workers", "2") == 0
    for name in ("main", "theta"):
        assert (side / "tables" / f"{name}.csv").read_text() == (serial / "tables" / f"{name}.csv").read_text()
    for f in serial.glob("runs/*/*/episodes.jsonl"):
        assert (side / f.relative_to(serial)).exists()


def test_shards_merge_into_the_unsharded_tables(room_set, tmp_path):
    whole = tmp_path / "whole"
    assert bench(whole, room_set, "--tables", "trigger") == 0
    for i in (0, 1):
        assert bench(tmp_path / f"s{i}", room_set, "--tables", "trigger", "--shard", f"{i}/2") == 0
    merged = tmp_path / "merged"
    assert bench(merged, room_set, "--tables", "trigger", "--merge", str(tmp_path / "s0"), str(tmp_path / "s1")) == 0
    assert (merged / "tables" / "trigger.csv").read_text() == (whole / "tables" / "trigger.csv").read_text()


def test_shard_auto_reads_the_launcher_environment(room_set, tmp_path, monkeypatch):
    monkeypatch.setenv("RANK", "1")
    monkeypatch.setenv("WORLD_SIZE", "2")
    assert bench(tmp_path / "r", room_set, "--tables", "trigger", "--shard", "auto") == 0
    rows = [json.loads(x) for f in (tmp_path / "r" / "shards" / "1").glob("runs/*/*/episodes.jsonl")
            for x in f.read_text().splitlines()]
    assert rows and {r["episode_id"] for r in rows} == {"room/001"}


@pytest.mark.parametrize("extra, words", [
    (("--tables", "main,figure9"), "--tables"),
    (("--reasoner", "oracle"), "--reasoner"),
    (("--fast-policy", "astar", "--workers", "0"), "--workers"),
    (("--shard", "3/2"), "--shard"),
    (("--fast-policy", "rl", "--checkpoint", "/nonexistent/rl.safetensors"), "no such checkpoint"),
    (("--set", "/nonexistent/episodes.json.gz"), "no such episode file"),
    (("--maps", "/nonexistent/maps"), "exclude each other"),
])
def test_bad_input_fails_in_one_line_before_any_episode(room_set, tmp_path, capsys, extra, words):
    out = tmp_path / "bad"
    assert bench(out, room_set, *extra) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and len(err.splitlines()) == 1
    assert not (out / "runs").exists()


def test_missing_shipped_reasoner_fails_before_any_episode(room_set, tmp_path, capsys, monkeypatch):
    import huma.hybrid.reasoners as vlm

    monkeypatch.setattr(vlm, "shipped_reasoner_dir", lambda policy="vlm": tmp_path / "none")
    out = tmp_path / "r"
    code = main(["bench", "--quick", "--set", str(room_set[1]), "--no-maps", "--fast-policy", "astar", "--out", str(out)])
    assert code == 2 and "shipped reasoner is missing" in capsys.readouterr().err
    assert not (out / "runs").exists()


def test_missing_map_folder_fails_before_any_episode(room_set, tmp_path, capsys):
    code = main(["bench", "--quick", "--set", str(room_set[1]), "--maps", str(tmp_path / "nomaps"), "--fast-policy",
                 "astar", "--reasoner", "teacher", "--out", str(tmp_path / "m")])
    assert code == 2 and "no such map YAML or folder" in capsys.readouterr().err
    assert not (tmp_path / "m" / "runs").exists()


def test_subsample_is_evenly_spaced_and_run_keys_ignore_labels():
    assert subsample(list(range(10)), 4) == [0, 2, 5, 7]
    assert subsample(list(range(3)), 5) == [0, 1, 2]
    a = Run(PolicySpec("huma", {"theta": 0.8}, label="huma"), "val", 10)
    b = Run(PolicySpec("huma", {"theta": 0.8}, label="huma theta=0.80"), "val", 10)
    c = Run(PolicySpec("huma", {"theta": 0.85}), "val", 10)
    assert a.key == b.key != c.key and a.key.startswith("val/huma-")


def test_map_set_is_built_into_the_results_folder(tmp_path):
    maps = Path(__file__).resolve().parents[3] / "shared" / "data" / "maps"
    if not maps.is_dir():
        pytest.skip(f"shared maps not found at {maps}")
    from huma.cli.bench import build_map_set
    from huma.errors import HumaError
    from huma.sim.episodes import read_episode_file

    path = build_map_set(sorted(maps.glob("*.yaml")), 3, 0, tmp_path)
    assert len(read_episode_file(path)) == 3
    assert build_map_set(sorted(maps.glob("*.yaml")), 3, 0, tmp_path) == path  # reused
    with pytest.raises(HumaError):
        build_map_set(sorted(maps.glob("*.yaml")), 4, 0, tmp_path)


def test_run_keys_change_when_the_weights_change(tmp_path):
    from huma.bench.paper import Run
    from huma.bench.runner import PolicySpec

    ckpt = tmp_path / "policy.safetensors"
    ckpt.write_bytes(b"first weights")
    run = Run(PolicySpec("rl", {"checkpoint": str(ckpt)}), "val")
    before = run.key
    ckpt.write_bytes(b"retrained weights!")
    assert run.key != before  # retrained weights never reuse the old episodes
    assert Run(PolicySpec("astar"), "val").key == Run(PolicySpec("astar"), "val").key


def test_the_latency_sweep_is_identical_serial_and_sharded_and_draws_its_plot(room_set, tmp_path):
    whole = tmp_path / "whole"
    assert bench(whole, room_set, "--tables", "latency") == 0
    table = (whole / "tables" / "latency.csv").read_text()
    assert table.count("async") == 4 and table.count("freeze") == 1  # one freeze row, four latencies per mode
    assert (whole / "plots" / "latency.png").stat().st_size > 0
    for i in (0, 1):
        assert bench(tmp_path / f"s{i}", room_set, "--tables", "latency", "--shard", f"{i}/2") == 0
    merged = tmp_path / "merged"
    assert bench(merged, room_set, "--tables", "latency", "--merge", str(tmp_path / "s0"), str(tmp_path / "s1")) == 0
    assert (merged / "tables" / "latency.csv").read_text() == table
