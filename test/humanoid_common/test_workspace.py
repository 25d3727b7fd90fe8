"""The workspace builds with colcon (the stock-install path) and exposes what `ros2 run` needs."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = {
    "humanoid_common": ["launch_graph", "run", "teleop_keyboard", "bag_record", "bag_play"],
    "lip_footstep_planner": ["footstep_planner"],
    "rl_locomotion_policy": ["policy", "train", "evaluate"],
    "state_estimator": ["state_estimator"],
    "motor_bridge": ["motor_bridge", "motor_emulator"],
    "mujoco_sim_bridge": ["sim_bridge", "render"],
}
# Executables that are ROS nodes (the others are command-line tools).
NODE_EXECUTABLES = [
    ("lip_footstep_planner", "footstep_planner"), ("rl_locomotion_policy", "policy"),
    ("state_estimator", "state_estimator"), ("motor_bridge", "motor_bridge"), ("motor_bridge", "motor_emulator"),
    ("mujoco_sim_bridge", "sim_bridge"),
]


@pytest.fixture(scope="module")
def fresh_install(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """colcon build (no symlinks) of a copy of src/ and config/ into a temporary workspace."""
    ws = tmp_path_factory.mktemp("ws")
    shutil.copytree(ROOT / "src", ws / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    shutil.copytree(ROOT / "config", ws / "config")
    colcon = Path(sys.executable).parent / "colcon"
    env = dict(os.environ, AMENT_PREFIX_PATH=str(Path(sys.prefix)))
    result = subprocess.run(
        [str(colcon), "--log-base", str(ws / "log"), "build", "--base-paths", "src",
         "--build-base", str(ws / "build"), "--install-base", str(ws / "install")],
        cwd=ws, env=env, capture_output=True, text=True, timeout=600,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return ws / "install"


@pytest.mark.slow
def test_ament_index_lists_every_package_and_executables_exist(fresh_install: Path) -> None:
    for package, executables in PACKAGES.items():
        prefix = fresh_install / package
        marker = prefix / "share" / "ament_index" / "resource_index" / "packages" / package
        assert marker.is_file(), f"ament index marker missing for {package}"
        assert (prefix / "share" / package / "package.xml").is_file()
        for exe in executables:
            path = prefix / "lib" / package / exe
            assert path.is_file() and os.access(path, os.X_OK), f"{path} missing or not executable"
    config = fresh_install / "humanoid_common" / "share" / "humanoid_common" / "config"
    assert (config / "mit_humanoid.xml").is_file() and (config / "robot.yaml").is_file()
    for package in PACKAGES:
        if package != "humanoid_common":
            assert (fresh_install / package / "share" / package / "config" / f"{package}.yaml").is_file()


@pytest.mark.slow
@pytest.mark.ros
def test_every_node_executable_starts_from_the_install(fresh_install: Path, domain_id: int, tmp_path: Path) -> None:
    """Each executable, resolved as `ros2 run` resolves it, comes up as a ROS node."""
    from humanoid_common.testing import RosProbe, ros_env

    prefixes = [str(fresh_install / p) for p in PACKAGES] + [sys.prefix]
    env = ros_env(domain_id)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(prefixes)
    env["HUMANOID_CONFIG_DIR"] = str(fresh_install / "humanoid_common" / "share" / "humanoid_common" / "config")
    env["PYTHONPATH"] = os.pathsep.join(
        str(fresh_install / p / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages")
        for p in PACKAGES
    )
    probe = RosProbe(domain_id)
    procs = []
    try:
        for package, exe in NODE_EXECUTABLES:
            log = open(tmp_path / f"{exe}.log", "w")
            cmd = [str(fresh_install / "humanoid_common" / "lib" / "humanoid_common" / "run"), package, exe,
                   "--ros-args", "-r", f"__node:=started_{exe}"]
            procs.append((exe, subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT), log))
        for exe, proc, _ in procs:
            probe.spin_until(
                lambda exe=exe, proc=proc: f"started_{exe}" in probe.node.get_node_names() or proc.poll() is not None,
                timeout=60, what=f"node started_{exe}",
            )
            assert proc.poll() is None, (tmp_path / f"{exe}.log").read_text()
    finally:
        for _, proc, _ in procs:
            proc.terminate()
        for _, proc, log in procs:
            # this test is about starting; a node slow to stop on a loaded machine is killed
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            log.close()
        probe.close()
