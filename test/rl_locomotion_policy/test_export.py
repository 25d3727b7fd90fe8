"""Smoke run: train a couple of iterations, export, reload, check the contract; bad files refused."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from humanoid_common.robot import load_robot_config
from rl_locomotion_policy.contract import PolicyContractError
from rl_locomotion_policy.export import load_policy
from rl_locomotion_policy.observation import OBSERVATION_SIZE

ROBOT = load_robot_config()


@pytest.mark.slow
def test_trained_policy_exports_and_reloads_with_its_contract(smoke_run: Path) -> None:
    assert (smoke_run / "model_1.pt").is_file() and (smoke_run / "train_record.json").is_file()
    policy = load_policy(smoke_run / "exported" / "policy.pt", ROBOT)
    assert policy.contract.joint_names == ROBOT.joint_names
    assert policy.contract.observation_size == OBSERVATION_SIZE
    actions = policy(np.zeros((3, OBSERVATION_SIZE), np.float32))
    assert actions.shape == (3, 10) and np.all(np.isfinite(actions))
    q_des = policy.joint_targets(np.full((1, 10), 100.0), ROBOT)
    assert np.all(q_des <= ROBOT.upper + 1e-12)
    import onnx

    model = onnx.load(str(smoke_run / "exported" / "policy.onnx"))
    assert any(p.key == "contract.json" for p in model.metadata_props)


@pytest.mark.slow
def test_resume_from_checkpoint_and_corrupt_checkpoint(smoke_run: Path, tmp_path: Path) -> None:
    from rl_locomotion_policy.train import main

    # resumed with the left-right mirror loss on (symmetry.py): it trains through rsl-rl's extension
    assert main(["--iterations", "1", "--num-envs", "8", "--run-dir", str(tmp_path / "r"), "--threads", "1",
                 "--resume", str(smoke_run / "model_1.pt"), "--mirror-loss", "0.5"]) == 0
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    assert main(["--iterations", "1", "--num-envs", "8", "--run-dir", str(tmp_path / "r2"), "--threads", "1",
                 "--resume", str(bad)]) == 2


@pytest.mark.slow
def test_mismatched_robot_is_refused_naming_the_field(smoke_run: Path) -> None:
    other = replace(ROBOT, q_ref=ROBOT.q_ref + 0.1, kp=40.0)
    with pytest.raises(PolicyContractError, match=r"q_ref.*kp 30.0 != robot 40.0"):
        load_policy(smoke_run / "exported" / "policy.pt", other)


def test_files_without_contract_or_corrupt_are_refused(tmp_path: Path) -> None:
    plain = tmp_path / "plain.pt"
    torch.jit.save(torch.jit.script(torch.nn.Linear(50, 10)), str(plain))
    with pytest.raises(PolicyContractError, match=r"carries no contract\.json"):
        load_policy(plain, ROBOT)
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"\x00\x01garbage")
    with pytest.raises(PolicyContractError, match="not a TorchScript policy"):
        load_policy(junk, ROBOT)
    with pytest.raises(FileNotFoundError):
        load_policy(tmp_path / "missing.pt", ROBOT)
