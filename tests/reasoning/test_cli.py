import argparse

from huma.cli.main import main
from huma.cli.vlm import register


def test_register_adds_all_vlm_commands():
    parser = argparse.ArgumentParser(prog="huma")
    register(parser.add_subparsers(dest="command", required=True))
    for argv in (["vlm", "init-tiny", "d"], ["vlm", "make-data", "d"], ["vlm", "train", "--model", "m", "--data", "x",
                 "--out", "o"], ["vlm", "eval", "--data", "x", "--model", "m"], ["vlm", "params"]):  # fmt: skip
        args = parser.parse_args(argv)
        assert callable(args.func)


def test_bad_arguments_are_one_line_errors(tmp_path, capsys):
    assert main(["vlm", "make-data", str(tmp_path), "--layouts", "5:2"]) == 2
    assert "--layouts: expected START:END" in capsys.readouterr().err
    assert main(["vlm", "eval", "--data", str(tmp_path / "none.jsonl"), "--model", "m"]) == 2
    assert "no such dataset file" in capsys.readouterr().err


def test_train_reads_every_data_file_and_names_a_missing_one(tmp_path, capsys):
    first = tmp_path / "a.jsonl"
    first.write_text("")
    missing = tmp_path / "b.jsonl"
    assert main(["vlm", "train", "--model", "m", "--data", str(first), str(missing), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "b.jsonl" in err and err.count("\n") == 1
