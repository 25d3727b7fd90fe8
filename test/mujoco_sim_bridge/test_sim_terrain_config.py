"""Terrain generation (seeded, gap geometry), its height field in MuJoCo, the height map message, parameters."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from humanoid_common import contract
from humanoid_common.paths import config_file
from humanoid_common.robot import load_robot_config
from mujoco_sim_bridge.config import PARAMETER_DEFAULTS, load_params_file, node_config_from_params
from mujoco_sim_bridge.simulator import build_model
from mujoco_sim_bridge.terrain import TerrainConfig, generate_terrain

ROBOT = load_robot_config()


def _ground_z(model: mujoco.MjModel, x: float, y: float) -> float:
    """Height of the first surface under (x, y), by a ray from 2 m straight down."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    geom = np.zeros(1, dtype=np.int32)
    dist = mujoco.mj_ray(model, data, np.array([x, y, 2.0]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geom)
    return 2.0 - dist


def test_rough_terrain_is_seeded_bounded_and_level_at_the_start() -> None:
    cfg = TerrainConfig(kind="rough", seed=7, rough_height=0.04)
    a, b = generate_terrain(cfg), generate_terrain(cfg)
    np.testing.assert_array_equal(a.heights, b.heights)
    assert not np.array_equal(a.heights, generate_terrain(TerrainConfig(kind="rough", seed=8)).heights)
    assert a.heights.min() >= 0.0 and a.heights.max() <= 0.04 and a.heights.std() > 0.005
    x, y = a.cell_centres()
    xx, yy = np.meshgrid(x, y)
    np.testing.assert_array_equal(a.heights[np.hypot(xx, yy) <= cfg.flat_radius], 0.0)
    assert a.shape == (81, 161)  # 4 m x 8 m at 0.05 m, vertices included


def test_gap_geometry_width_spacing_and_depth() -> None:
    cfg = TerrainConfig(kind="gaps", gap_start=0.6, gap_width=0.1, gap_spacing=0.5, gap_depth=0.5)
    t = generate_terrain(cfg)
    x, _ = t.cell_centres()
    gap_columns = x[t.gap.all(axis=0)]
    # cells whose centre lies in [0.6, 0.7), [1.1, 1.2), ...: two 0.05 m cells per gap
    np.testing.assert_allclose(gap_columns[:6], [0.6, 0.65, 1.1, 1.15, 1.6, 1.65], atol=1e-9)
    assert not t.gap[:, x < 0.6].any()
    np.testing.assert_array_equal(t.heights[t.gap], -0.5)
    np.testing.assert_array_equal(t.heights[~t.gap], 0.0)
    hm = t.height_map()
    assert hm.dtype == np.float32 and np.isnan(hm[t.gap]).all() and not np.isnan(hm[~t.gap]).any()


@pytest.mark.parametrize("kind", ["rough", "gaps"])
def test_height_field_in_the_model_matches_the_grid(kind: str) -> None:
    t = generate_terrain(TerrainConfig(kind=kind, seed=3))
    model = build_model(ROBOT, t)
    assert model.nhfield == 1
    x, y = t.cell_centres()
    for i, j in [(5, 100), (40, 120), (70, 30), (60, 150)]:
        # at a vertex the surface is the grid value (hfield data are float32)
        assert _ground_z(model, x[j], y[i]) == pytest.approx(t.heights[i, j], abs=1e-4)


def test_flat_terrain_keeps_the_plane() -> None:
    model = build_model(ROBOT, generate_terrain(TerrainConfig()))
    assert model.nhfield == 0 and _ground_z(model, 1.0, 0.3) == pytest.approx(0.0, abs=1e-9)


def test_height_map_message_in_the_contract_format() -> None:
    from mujoco_sim_bridge.messages import height_map_msg

    t = generate_terrain(TerrainConfig(kind="gaps"))
    msg = height_map_msg(t)
    rows, cols = msg.layout.dim
    assert contract.decode_height_map_label(rows.label) == ("y", -2.0, 0.05)
    assert contract.decode_height_map_label(cols.label) == ("x", -2.0, 0.05)
    assert (rows.size, cols.size, rows.stride, cols.stride) == (81, 161, 81 * 161, 161)
    grid = np.array(msg.data, dtype=np.float32).reshape(81, 161)
    np.testing.assert_array_equal(np.isnan(grid), t.gap)


def test_parameter_file_repeats_the_declared_defaults() -> None:
    params = load_params_file(config_file("mujoco_sim_bridge.yaml"))
    assert params == PARAMETER_DEFAULTS
    assert node_config_from_params(params).timing_mode == "realtime"


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ({"timing_mode": "slow"}, "timing_mode"),
        ({"sensor_rate": 0.0}, "sensor_rate"),
        ({"imu.gyro_bias": [0.0, 1.0]}, "imu.gyro_bias"),
        ({"terrain.kind": "stairs"}, "terrain.kind"),
        ({"terrain.gap_spacing": 0.05}, "gap_spacing"),
        ({"terrain.resolution": "fine"}, "terrain.resolution"),
        ({"typo": 1}, "unknown parameter"),
    ],
)
def test_bad_parameters_are_rejected_by_name(override: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        node_config_from_params(override)


def test_height_outside_the_grid_is_the_lowered_floor() -> None:
    t = generate_terrain(TerrainConfig(kind="gaps", gap_depth=0.4))
    model = build_model(ROBOT, t)
    assert t.height_at(20.0, 0.0) == -0.4
    assert _ground_z(model, 20.0, 0.0) == pytest.approx(-0.4, abs=1e-9)
    assert generate_terrain(TerrainConfig()).height_at(20.0, 0.0) == 0.0
