"""A recorded run: qpos frames with their sim times and the terrain, as one .npz (no ROS).

The node writes it (parameter record_path), `render --qpos` replays it.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from mujoco_sim_bridge.terrain import TerrainConfig


def save_recording(path: Path | str, times: np.ndarray, qpos: np.ndarray, terrain: TerrainConfig) -> None:
    """times (n,) s, qpos (n, nq); the terrain parameters are stored as JSON."""
    np.savez(path, time=np.asarray(times, dtype=float), qpos=np.asarray(qpos, dtype=float),
             terrain=json.dumps(asdict(terrain)))


def load_recording(path: Path | str) -> tuple[np.ndarray, np.ndarray, TerrainConfig]:
    """(times (n,), qpos (n, nq), terrain) from save_recording's file."""
    with np.load(path) as data:
        return data["time"], data["qpos"], TerrainConfig(**json.loads(str(data["terrain"])))
