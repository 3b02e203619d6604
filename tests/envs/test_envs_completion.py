import pytest
import torch

from dextag.envs.completion import completion


def test_completion_hand_computed():
    tracked = torch.tensor([0, 50, 99, 30, 10])
    start = torch.tensor([0, 0, 0, 40, 0])
    length = torch.tensor([100, 100, 100, 100, 1])
    got = completion(tracked, start, length).tolist()
    assert got == pytest.approx([0.0, 50 / 99, 1.0, 30 / 59, 1.0])
