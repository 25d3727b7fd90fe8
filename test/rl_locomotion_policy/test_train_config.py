"""PPO settings: Table II values, and the mirror-loss option wired to rsl-rl's symmetry extension."""

from __future__ import annotations

import pytest
from rsl_rl.utils import resolve_callable

from rl_locomotion_policy.symmetry import augment_with_mirror
from rl_locomotion_policy.train_config import ppo_runner_config


def test_table_ii_values_and_no_symmetry_by_default() -> None:
    alg = ppo_runner_config("r")["algorithm"]
    assert (alg["learning_rate"], alg["desired_kl"], alg["gamma"], alg["lam"]) == (1e-5, 0.01, 0.99, 0.95)
    assert alg["symmetry_cfg"] is None


def test_mirror_loss_turns_on_rsl_rl_symmetry_with_our_mirror() -> None:
    sym = ppo_runner_config("r", mirror_loss=0.5)["algorithm"]["symmetry_cfg"]
    assert sym["use_mirror_loss"] and not sym["use_data_augmentation"] and sym["mirror_loss_coeff"] == 0.5
    assert resolve_callable(sym["data_augmentation_func"]) is augment_with_mirror
    with pytest.raises(ValueError, match="mirror_loss"):
        ppo_runner_config("r", mirror_loss=-1.0)
