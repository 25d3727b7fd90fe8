"""Shared fixtures. Sources are importable from src/ even without sourcing the workspace."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
for package_dir in sorted((ROOT / "src").iterdir()):
    if (package_dir / "package.xml").is_file() and str(package_dir) not in sys.path:
        sys.path.insert(0, str(package_dir))

# No test may send discovery traffic off this machine.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


@pytest.fixture
def domain_id() -> int:
    from humanoid_common.testing import next_domain_id

    return next_domain_id()


@pytest.fixture
def probe(domain_id: int) -> Iterator[object]:
    """An rclpy node in this test's private domain."""
    from humanoid_common.testing import RosProbe

    p = RosProbe(domain_id)
    yield p
    p.close()


@pytest.fixture
def start_node(domain_id: int, tmp_path: Path) -> Iterator[object]:
    """start_node(package, executable, ros_args=[...]) -> NodeProcess; all stopped at the end."""
    from humanoid_common.testing import NodeProcess

    started: list[NodeProcess] = []

    def _start(package: str, executable: str, ros_args: list[str] | None = None,
               args: list[str] | None = None) -> NodeProcess:
        proc = NodeProcess(package, executable, domain_id, tmp_path, ros_args, args)
        started.append(proc)
        return proc

    yield _start
    for proc in started:
        proc.stop()


@pytest.fixture(scope="session")
def smoke_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One 2-iteration smoke training run per test session (8 environments): its folder holds
    model_0.pt, model_1.pt, train_record.json and exported/policy.pt (+ .onnx). Untrained:
    for tests of the plumbing, never of walking. Made from committed files only."""
    from rl_locomotion_policy.train import main

    run = tmp_path_factory.mktemp("smoke_run")
    assert main(["--iterations", "2", "--num-envs", "8", "--run-dir", str(run), "--threads", "1",
                 "--save-interval", "1"]) == 0
    return run


@pytest.fixture(scope="session")
def smoke_policy(smoke_run: Path) -> Path:
    """The smoke run's exported TorchScript policy (with its contract)."""
    return smoke_run / "exported" / "policy.pt"
