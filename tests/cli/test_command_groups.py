"""``huma CMD`` imports only CMD's command group, and each group adds exactly the commands it declares."""

import argparse
import importlib
import subprocess
import sys

import pytest

from huma.cli.main import COMMAND_GROUPS, build_parser


@pytest.mark.parametrize("module", sorted(COMMAND_GROUPS))
def test_each_group_adds_the_commands_it_declares(module):
    sub = argparse.ArgumentParser().add_subparsers()
    importlib.import_module(module).register(sub)
    assert tuple(sub.choices) == COMMAND_GROUPS[module]


def test_the_whole_parser_knows_every_group_and_a_command_gets_its_own():
    assert {"train", "rl", "vlm", "ros", "bench", "layouts", "pedestrians", "eval"} <= set(
        build_parser()._subparsers._group_actions[0].choices)
    args = build_parser("rl").parse_args(["rl", "params"])
    assert args.rl_command == "params"
    with pytest.raises(SystemExit):  # an unknown command is refused with the whole list
        build_parser("evall").parse_args(["evall"])


def test_an_eval_command_line_is_parsed_without_importing_torch():
    code = ("import sys; from huma.cli.main import build_parser; "
            "build_parser('eval').parse_args(['eval', '--policy', 'astar', '--out', 'x']); "
            "print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == "False"
