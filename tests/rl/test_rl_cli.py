import argparse

from huma.rl import checkpoint as ckpt
from huma.cli.main import main
from huma.cli.train import register


def toy_run(algorithm, run, total_steps, *extra):
    """A few seconds of training on the toy env, with checkpoints every update."""
    return ["train", algorithm, "--env", "toy", "--run-dir", str(run), "--num-envs", "2", "--num-steps", "8",
            "--total-steps", str(total_steps), "--checkpoint-interval", "1", "--no-progress", "--device", "cpu", *extra]


def test_params_prints_both_presets(capsys):
    assert main(["rl", "params"]) == 0
    out = capsys.readouterr().out
    assert "falcon" in out and "12,454,917" in out
    assert "small" in out and "753,117" in out


def test_train_bc_then_export_and_plot_on_the_toy_env(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(toy_run("rl", run, 32, "--bc-warmstart", "16")) == 0
    assert (run / "bc" / "final.safetensors").is_file() and (run / "final.safetensors").is_file()
    assert (run / "metrics.csv").read_text().startswith("update,env_steps")
    assert list((run / "tb").glob("events.out.tfevents.*"))
    out = tmp_path / "w.safetensors"
    assert main(["rl", "export", str(run), str(out)]) == 0
    tensors, meta = ckpt.read_tensors(out)
    assert all(k.startswith("net.") for k in tensors)  # no aux heads, no optimizer
    assert '"algorithm": "ppo"' in meta["train_config"] and "counters" in meta
    assert main(["rl", "plot", str(run), str(tmp_path / "curve.png")]) == 0
    assert (tmp_path / "curve.png").stat().st_size > 1000


def test_bad_checkpoint_is_a_one_line_error(tmp_path, capsys):
    bad = tmp_path / "x.pth"
    bad.write_bytes(b"\x80\x04not safetensors")
    assert main(["rl", "export", str(bad), str(tmp_path / "o.safetensors")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("huma: error: ") and "x.pth" in err and err.count("\n") == 1


def test_register_builds_the_train_and_rl_parsers():
    parser = argparse.ArgumentParser(prog="huma")
    sub = parser.add_subparsers(dest="command")
    register(sub)
    args = parser.parse_args(["train", "rl", "--run-dir", "r", "--lr", "1e-3", "--bc-warmstart", "5"])
    assert args.ppo_lr == 1e-3 and args.warmstart_steps == 5 and args.algorithm == "ppo"
    args = parser.parse_args(["train", "bc", "--run-dir", "r", "--dagger", "--expert", "astar"])
    assert args.algorithm == "bc" and args.dagger and args.expert == "astar"


def test_hidden_size_overrides_the_presets_lstm_width(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(toy_run("bc", run, 16, "--hidden-size", "24")) == 0
    out = tmp_path / "w.safetensors"
    assert main(["rl", "export", str(run), str(out)]) == 0
    cfg = ckpt.load_inference(out).cfg
    assert cfg.hidden_size == 24 and cfg.name == "small-h24"
    assert main(toy_run("bc", tmp_path / "bad", 16, "--hidden-size", "0")) == 2
    assert "--hidden-size must be a positive number" in capsys.readouterr().err
