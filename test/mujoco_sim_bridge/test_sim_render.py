"""Off-screen rendering: a few tiny frames of a simulated run and of a recorded one.

The renderer runs as its own process (as users run it): MuJoCo picks its GL backend
(MUJOCO_GL, default egl here) once per process, at import.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from humanoid_common.robot import load_robot_config
from mujoco_sim_bridge import render
from mujoco_sim_bridge.harness import harness_qpos
from mujoco_sim_bridge.recording import save_recording
from mujoco_sim_bridge.simulator import Simulator
from mujoco_sim_bridge.terrain import TerrainConfig

SMALL = ["--width", "64", "--height", "48"]


def _render(*args: str) -> None:
    # this process's sys.path carries src/ (conftest) even when the workspace is not sourced
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.run([sys.executable, "-m", "mujoco_sim_bridge.render", *args, *SMALL],
                          capture_output=True, text=True, env=env, timeout=120)
    if proc.returncode != 0 and ("GL" in proc.stderr or "EGL" in proc.stderr):
        pytest.skip(f"no off-screen GL context (MUJOCO_GL={env['MUJOCO_GL']}): {proc.stderr[-300:]}")
    assert proc.returncode == 0, proc.stderr


def test_output_kind_by_name() -> None:
    assert render.output_kind(Path("frames")) == "png"
    assert render.output_kind(Path("a.GIF")) == "gif" and render.output_kind(Path("a.mp4")) == "mp4"
    with pytest.raises(ValueError, match="folder"):
        render.output_kind(Path("a.avi"))


def test_renders_a_simulated_run_to_png_frames(tmp_path: Path) -> None:
    from PIL import Image

    out = tmp_path / "frames"
    _render("--out", str(out), "--duration", "0.1")
    frames = sorted(out.glob("frame_*.png"))
    assert len(frames) == 3  # 0.1 s at 30 fps
    rgb = np.asarray(Image.open(frames[0]))
    assert rgb.shape == (48, 64, 3) and rgb.std() > 1.0  # not a blank image


def test_replays_a_recording_to_a_gif(tmp_path: Path) -> None:
    sim = Simulator(load_robot_config())
    qpos = np.stack([harness_qpos(sim.model, sim.robot)] * 2)
    recording = tmp_path / "run.npz"
    save_recording(recording, np.array([0.0, 1 / 30]), qpos, TerrainConfig(kind="gaps"))
    out = tmp_path / "run.gif"
    _render("--qpos", str(recording), "--out", str(out))
    assert out.stat().st_size > 0
