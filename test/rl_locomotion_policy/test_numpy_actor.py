"""The numpy forward pass of an exported actor: hand-computed on a tiny network, equal to
torch on the committed policy, and refused for any module it does not reproduce."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from humanoid_common.robot import load_robot_config
from rl_locomotion_policy.export import load_policy
from rl_locomotion_policy.numpy_actor import NumpyActor

WALK_POLICY = Path(__file__).resolve().parents[2] / "src/rl_locomotion_policy/policies/walk/policy.pt"


# Stand-ins with the class names rsl-rl's TorchScript export carries (original_name).
class EmpiricalNormalization(torch.nn.Module):
    def __init__(self, mean: list[float], std: list[float]) -> None:
        super().__init__()
        self.eps = 0.01
        self.register_buffer("_mean", torch.tensor([mean]))
        self.register_buffer("_std", torch.tensor([std]))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self._mean) / (self._std + self.eps)


class _IdentityDeterministicOutput(torch.nn.Module):
    def __init__(self, gain: float = 1.0) -> None:
        super().__init__()
        self.gain = gain

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.gain


class Actor(torch.nn.Module):
    def __init__(self, activation: torch.nn.Module, gain: float = 1.0) -> None:
        super().__init__()
        self.obs_normalizer = EmpiricalNormalization([1.0, -1.0], [0.99, 1.99])
        first, last = torch.nn.Linear(2, 2), torch.nn.Linear(2, 1)
        with torch.no_grad():
            first.weight.copy_(torch.tensor([[1.0, 0.0], [0.5, -2.0]]))
            first.bias.copy_(torch.tensor([0.0, -1.0]))
            last.weight.copy_(torch.tensor([[2.0, 3.0]]))
            last.bias.copy_(torch.tensor([0.25]))
        self.mlp = torch.nn.Sequential(first, activation, last)
        self.deterministic_output = _IdentityDeterministicOutput(gain)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.deterministic_output(self.mlp(self.obs_normalizer(x)))


def test_the_tiny_actor_gives_the_hand_computed_action() -> None:
    actor = NumpyActor.from_module(torch.jit.script(Actor(torch.nn.ELU())), observation_size=2)
    assert actor is not None
    # obs (2, 1): normalised (1, 1) (std + eps = 1, 2); hidden (1, 0.5 - 2 - 1 = -2.5) -> ELU (1, e^-2.5 - 1);
    # to 1e-6: the weights and buffers were float32 in torch (0.99 + 0.01 is 1 within 3e-8 there)
    expected = 2.0 * 1.0 + 3.0 * (math.exp(-2.5) - 1.0) + 0.25
    assert actor(np.array([[2.0, 1.0]]))[0, 0] == pytest.approx(expected, abs=1e-6)


def test_a_module_of_another_structure_or_output_stays_on_torch() -> None:
    assert NumpyActor.from_module(torch.jit.script(Actor(torch.nn.Tanh())), observation_size=2) is None
    # right names, different arithmetic: the self-check against torch refuses it
    assert NumpyActor.from_module(torch.jit.script(Actor(torch.nn.ELU(), gain=2.0)), observation_size=2) is None
    assert NumpyActor.from_module(torch.jit.script(Actor(torch.nn.ELU())), observation_size=3) is None


@pytest.mark.skipif(not WALK_POLICY.is_file(), reason="no walking policy committed")
def test_the_committed_policy_runs_in_numpy_with_torch_s_actions() -> None:
    policy = load_policy(WALK_POLICY, load_robot_config())
    assert policy.backend == "numpy"
    rng = np.random.default_rng(7)
    obs = rng.standard_normal((32, policy.contract.observation_size)).astype(np.float32)
    assert np.abs(policy(obs) - policy.torch_forward(obs)).max() < 1e-5
