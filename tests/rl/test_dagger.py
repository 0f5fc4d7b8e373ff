import numpy as np
import pytest
import torch

from huma.rl.bc import BCConfig, dagger_behaviour


def _expert(obs, infos, previous):
    return np.zeros(len(previous), dtype=np.int64)  # always STOP


def _run(student_action: str, beta: float, logits: torch.Tensor):
    behaviour = dagger_behaviour(_expert, beta, torch.Generator().manual_seed(0), student_action)
    return behaviour(logits, {}, [{}] * len(logits), np.full(len(logits), -1))


def test_argmax_student_executes_its_argmax_and_is_labelled_by_the_expert():
    logits = torch.tensor([[0.0, 0.1, 3.0, 0.2]] * 64)
    executed, labels = _run("argmax", 0.0, logits)
    assert executed.tolist() == [2] * 64
    assert labels.tolist() == [0] * 64


def test_sampling_student_spreads_over_the_softmax():
    logits = torch.zeros(256, 4)
    executed, _ = _run("sample", 0.0, logits)
    assert set(executed.tolist()) == {0, 1, 2, 3}


def test_beta_one_executes_the_expert():
    executed, labels = _run("argmax", 1.0, torch.tensor([[0.0, 5.0, 0.0, 0.0]] * 8))
    assert executed.tolist() == labels.tolist() == [0] * 8


def test_unknown_student_action_is_rejected():
    with pytest.raises(ValueError, match="student_action"):
        BCConfig(student_action="greedy")
