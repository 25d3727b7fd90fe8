"""A checkpoint migrated to a wider observation acts exactly as before."""

from __future__ import annotations

import pytest
import torch

from rl_locomotion_policy.migrate_checkpoint import migrate, term_position
from rl_locomotion_policy.observation import OBSERVATION_SIZE

HIDDEN = 8


def _network(width: int, generator: torch.Generator) -> dict[str, torch.Tensor]:
    return {
        "obs_normalizer._mean": torch.randn(1, width, generator=generator),
        "obs_normalizer._var": torch.rand(1, width, generator=generator) + 0.5,
        "obs_normalizer._std": torch.rand(1, width, generator=generator) + 0.5,
        "obs_normalizer.count": torch.tensor(1000),
        "mlp.0.weight": torch.randn(HIDDEN, width, generator=generator),
        "mlp.0.bias": torch.randn(HIDDEN, generator=generator),
    }


def _first_layer(net: dict[str, torch.Tensor], obs: torch.Tensor) -> torch.Tensor:
    normalised = (obs - net["obs_normalizer._mean"]) / net["obs_normalizer._std"]
    return normalised @ net["mlp.0.weight"].T + net["mlp.0.bias"]


def _checkpoint(width: int) -> dict:
    g = torch.Generator().manual_seed(0)
    moments = {"exp_avg": torch.randn(HIDDEN, width, generator=g), "exp_avg_sq": torch.rand(HIDDEN, width, generator=g)}
    return {"actor_state_dict": _network(width, g), "critic_state_dict": _network(width, g),
            "optimizer_state_dict": {"state": {0: moments, 1: {"exp_avg": torch.zeros(HIDDEN)}}, "param_groups": []},
            "iter": 7}


def test_migrated_network_ignores_the_new_inputs_and_keeps_the_old_ones() -> None:
    at, count = term_position("base_heading")
    assert (at, count) == (4, 2)  # after base height (1) and world-frame velocity (3)
    old = _checkpoint(OBSERVATION_SIZE - count)
    new = migrate(old, "base_heading")
    obs_old = torch.randn(5, OBSERVATION_SIZE - count)
    heading = torch.randn(5, count) * 3.0  # any value: its weights are zero
    obs_new = torch.cat([obs_old[:, :at], heading, obs_old[:, at:]], 1)
    for net in ("actor_state_dict", "critic_state_dict"):
        torch.testing.assert_close(_first_layer(new[net], obs_new), _first_layer(old[net], obs_old))
        assert new[net]["mlp.0.weight"].shape == (HIDDEN, OBSERVATION_SIZE)
        assert new[net]["obs_normalizer._var"][0, at:at + count].tolist() == [1.0, 1.0]
    moment = new["optimizer_state_dict"]["state"][0]["exp_avg"]
    assert moment.shape == (HIDDEN, OBSERVATION_SIZE) and not moment[:, at:at + count].any()
    assert new["iter"] == 7


def test_migrating_a_checkpoint_of_the_wrong_width_names_it() -> None:
    with pytest.raises(ValueError, match="takes 40 inputs"):
        migrate(_checkpoint(40), "base_heading")
    with pytest.raises(KeyError, match="no term 'base_yaw'"):
        migrate(_checkpoint(OBSERVATION_SIZE - 2), "base_yaw")
