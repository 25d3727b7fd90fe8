"""Export a trained actor with its contract, and load it back with validation.

TorchScript (policy.pt, contract in the extra file contract.json) and ONNX (policy.onnx,
contract in the model's metadata_props). rsl-rl's export modules already fold the
observation normaliser into the network and output the deterministic mean action.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import torch

from humanoid_common.robot import RobotConfig
from rl_locomotion_policy.contract import PolicyContract, PolicyContractError, check_contract
from rl_locomotion_policy.numpy_actor import NumpyActor

CONTRACT_FILE = "contract.json"


def export_torchscript(actor: torch.nn.Module, contract: PolicyContract, path: Path) -> Path:
    """actor: an rsl-rl MLPModel (its as_jit() copy is scripted)."""
    scripted = torch.jit.script(actor.as_jit().to("cpu").eval())
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.jit.save(scripted, str(path), _extra_files={CONTRACT_FILE: contract.to_json()})
    return path


def export_onnx(actor: torch.nn.Module, contract: PolicyContract, path: Path) -> Path:
    import onnx

    module = actor.as_onnx(verbose=False).to("cpu").eval()
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.onnx.export(module, module.get_dummy_inputs(), str(path), export_params=True, opset_version=18,
                      input_names=module.input_names, output_names=module.output_names, external_data=False)
    model = onnx.load(str(path))
    entry = model.metadata_props.add()
    entry.key, entry.value = CONTRACT_FILE, contract.to_json()
    onnx.save(model, str(path))
    return path


class LoadedPolicy:
    """A TorchScript policy and its validated contract: obs (B, n) float32 -> actions (B, 10).

    The forward pass runs in numpy where the module has the structure rsl-rl exports and
    agrees with it (numpy_actor: `backend` says which); torch otherwise."""

    def __init__(self, module: torch.jit.ScriptModule, contract: PolicyContract) -> None:
        self.module = module
        self.contract = contract
        self._numpy = NumpyActor.from_module(module, contract.observation_size)
        self.backend = "torch" if self._numpy is None else "numpy"

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if obs.ndim != 2 or obs.shape[1] != self.contract.observation_size:
            raise ValueError(f"observation shape {obs.shape}, expected (B, {self.contract.observation_size})")
        if self._numpy is not None:
            return self._numpy(obs)
        return self.torch_forward(obs)

    def torch_forward(self, obs: np.ndarray) -> np.ndarray:
        """The TorchScript module's actions, whatever the backend."""
        with torch.inference_mode():
            return self.module(torch.as_tensor(obs, dtype=torch.float32)).numpy().astype(float)

    def warm_up(self, calls: int = 20) -> float:
        """Run `calls` forward passes on a zero observation; the last one's duration (s).
        TorchScript's profiling executor optimises the graph during the first calls (tens of
        ms each), so a control loop must not meet them on its first ticks."""
        import time

        obs = np.zeros((1, self.contract.observation_size), np.float32)
        duration = 0.0
        for _ in range(calls):
            start = time.perf_counter()
            self(obs)
            duration = time.perf_counter() - start
        return duration

    def joint_targets(self, actions: np.ndarray, robot: RobotConfig) -> np.ndarray:
        """q_des = clamp(q_ref + scale * clip(a)) to the joint limits (Sec. IV-B)."""
        a = np.clip(actions, -self.contract.action_clip, self.contract.action_clip)
        return robot.clamp_to_limits(np.asarray(self.contract.q_ref) + self.contract.action_scale * a)


def load_policy(path: Path, robot: RobotConfig) -> LoadedPolicy:
    """Load policy.pt and refuse it unless its contract matches the robot configuration."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"policy file not found: {path}")
    extra = {CONTRACT_FILE: ""}
    try:
        module = torch.jit.load(str(path), map_location="cpu", _extra_files=extra)
    except (RuntimeError, ValueError) as err:
        raise PolicyContractError(f"{path} is not a TorchScript policy: {err}") from err
    if not extra[CONTRACT_FILE]:
        raise PolicyContractError(f"{path} carries no {CONTRACT_FILE}: export it with rl_locomotion_policy.export")
    contract = PolicyContract.from_json(extra[CONTRACT_FILE])
    check_contract(contract, robot)
    return LoadedPolicy(module.eval(), contract)


def export_checkpoint(checkpoint: Path, out_dir: Path, commit: str = "unknown") -> tuple[Path, Path]:
    """Rebuild the actor of an rsl-rl checkpoint (model_<it>.pt) and export both formats."""
    from dataclasses import replace

    from rsl_rl.runners import OnPolicyRunner

    from humanoid_common.robot import load_robot_config
    from rl_locomotion_policy.contract import contract_for
    from rl_locomotion_policy.env import StepTrackingEnv
    from rl_locomotion_policy.env_config import EnvConfig
    from rl_locomotion_policy.train_config import ppo_runner_config

    robot = load_robot_config()
    env_cfg = replace(EnvConfig(), num_envs=2, randomization=None, nthread=1)
    env = StepTrackingEnv(env_cfg, robot)
    runner = OnPolicyRunner(env, ppo_runner_config("export"), log_dir=None, device="cpu")
    try:
        runner.load(str(checkpoint))
    except (RuntimeError, KeyError, EOFError, FileNotFoundError, pickle.UnpicklingError) as err:
        raise PolicyContractError(f"checkpoint {checkpoint} cannot be loaded: {err}") from err
    actor = runner.alg.get_policy()
    contract = contract_for(robot, env_cfg.action_scale, env_cfg.action_clip, commit)
    return (export_torchscript(actor, contract, out_dir / "policy.pt"),
            export_onnx(actor, contract, out_dir / "policy.onnx"))


def main(argv: list[str] | None = None) -> int:
    import argparse
    import sys

    from rl_locomotion_policy.train import git_commit

    parser = argparse.ArgumentParser(description="export an rsl-rl checkpoint with its contract")
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("--out", type=Path, default=Path("policies/latest"))
    args = parser.parse_args(argv)
    try:
        paths = export_checkpoint(args.checkpoint, args.out, git_commit())
    except (PolicyContractError, FileNotFoundError) as err:
        print(f"export: {err}", file=sys.stderr)
        return 2
    print("exported", *paths)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
