"""Averaging checkpoints: hand-computed means, the normaliser's std from the mean variance,
mismatches refused; an averaged smoke-run checkpoint exports."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from humanoid_common.robot import load_robot_config
from rl_locomotion_policy.average_checkpoints import AverageError, average_checkpoints, average_state_dicts, main
from rl_locomotion_policy.export import export_checkpoint, load_policy
from rl_locomotion_policy.observation import OBSERVATION_SIZE


def _state(weight: list[float], var: float, count: int) -> dict[str, torch.Tensor]:
    return {"obs_normalizer._var": torch.tensor([[var]]), "obs_normalizer._std": torch.tensor([[math.sqrt(var)]]),
            "obs_normalizer.count": torch.tensor(count), "mlp.0.weight": torch.tensor([weight])}


def _checkpoint(weight: list[float], var: float, it: int) -> dict:
    return {"actor_state_dict": _state(weight, var, it), "critic_state_dict": _state(weight, var, it), "iter": it}


def test_weights_are_the_element_wise_mean_and_the_counter_is_the_last() -> None:
    averaged = average_state_dicts([_state([1.0, 2.0], 1.0, 10), _state([3.0, 6.0], 9.0, 20)])
    assert averaged["mlp.0.weight"].tolist() == [[2.0, 4.0]]
    assert averaged["obs_normalizer._var"].item() == 5.0
    assert averaged["obs_normalizer.count"].item() == 20


def test_normaliser_std_is_the_root_of_the_mean_variance_not_the_mean_std() -> None:
    averaged = average_state_dicts([_state([0.0], 1.0, 1), _state([0.0], 9.0, 1)])
    # the mean of the stds would be (1 + 3) / 2 = 2; rsl-rl keeps std = sqrt(var)
    assert averaged["obs_normalizer._std"].item() == pytest.approx(math.sqrt(5.0))


def test_checkpoint_keeps_the_last_iteration_and_records_the_inputs() -> None:
    averaged = average_checkpoints([_checkpoint([1.0], 1.0, 5800), _checkpoint([2.0], 1.0, 5825),
                                    _checkpoint([6.0], 1.0, 5850)])
    assert averaged["iter"] == 5850 and averaged["averaged_from"] == [5800, 5825, 5850]
    assert averaged["actor_state_dict"]["mlp.0.weight"].item() == pytest.approx(3.0)


def test_entries_are_matched_by_name_not_by_order() -> None:
    first = _state([1.0], 1.0, 1)
    reordered = dict(reversed(list(_state([3.0], 1.0, 2).items())))
    assert average_state_dicts([first, reordered])["mlp.0.weight"].item() == pytest.approx(2.0)


def test_mismatches_are_refused_with_the_entry_named() -> None:
    with pytest.raises(AverageError, match=r"mlp\.0\.weight.*different shapes"):
        average_state_dicts([_state([1.0], 1.0, 1), _state([1.0, 2.0], 1.0, 1)])
    extra = {**_state([1.0], 1.0, 1), "mlp.2.bias": torch.zeros(1)}
    with pytest.raises(AverageError, match=r"mlp\.2\.bias"):
        average_state_dicts([extra, _state([1.0], 1.0, 1)])
    with pytest.raises(AverageError, match="not finite"):
        average_state_dicts([_state([math.nan], 1.0, 1), _state([1.0], 1.0, 1)])
    with pytest.raises(AverageError, match="at least two"):
        average_checkpoints([_checkpoint([1.0], 1.0, 1)])
    with pytest.raises(AverageError, match="not a training checkpoint"):
        average_checkpoints([_checkpoint([1.0], 1.0, 1), {"iter": 2}])


def test_command_refuses_a_corrupt_file(tmp_path: Path) -> None:
    good, bad = tmp_path / "good.pt", tmp_path / "bad.pt"
    torch.save(_checkpoint([1.0], 1.0, 1), good)
    bad.write_bytes(b"not a checkpoint")
    assert main([str(tmp_path / "out.pt"), str(good), str(bad)]) == 2
    assert not (tmp_path / "out.pt").exists()


@pytest.mark.slow
def test_averaged_smoke_checkpoint_exports_a_policy_with_the_mean_weights(smoke_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "averaged.pt"
    assert main([str(out), str(smoke_run / "model_0.pt"), str(smoke_run / "model_1.pt")]) == 0
    first = [torch.load(smoke_run / f"model_{i}.pt", weights_only=False)["actor_state_dict"]["mlp.0.weight"]
             for i in (0, 1)]
    averaged = torch.load(out, weights_only=False)
    assert averaged["averaged_from"] == [0, 1]
    assert torch.allclose(averaged["actor_state_dict"]["mlp.0.weight"], (first[0] + first[1]) / 2)
    export_checkpoint(out, tmp_path / "exported")
    policy = load_policy(tmp_path / "exported" / "policy.pt", load_robot_config())
    actions = policy(np.zeros((2, OBSERVATION_SIZE), np.float32))
    assert actions.shape == (2, 10) and np.all(np.isfinite(actions))
