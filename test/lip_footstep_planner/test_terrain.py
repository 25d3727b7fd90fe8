"""Terrain: height under a target, gap and steep edge -> nearest flat cell, plan integration."""

from __future__ import annotations

import numpy as np
import pytest

from lip_footstep_planner.gait import gait_state
from lip_footstep_planner.planner import FootstepPlanner, PlannerConfig
from lip_footstep_planner.terrain import HeightMap, Terrain, TerrainConfig, flat_cells, place_on_terrain

RES = 0.02


def grid(nx: int = 101, ny: int = 51, x0: float = -1.0, y0: float = -0.5) -> tuple[np.ndarray, float, float]:
    return np.zeros((ny, nx)), x0, y0


def test_height_lookup_uses_the_nearest_cell_and_the_contract_axes() -> None:
    h, x0, y0 = grid()
    h[:, 60:] = 0.10  # columns run along x: x >= x0 + 60 * RES = 0.2 m is a 10 cm step up
    h[30, 10] = 0.05  # row 30 -> y = 0.1, column 10 -> x = -0.8
    hm = HeightMap(h, x0, y0, RES)
    pts = np.array([[0.0, 0.0], [0.205, -0.3], [0.189, 0.4], [-0.8, 0.1], [-0.791, 0.109], [5.0, 0.0]])
    np.testing.assert_allclose(hm.height_at(pts), [0.0, 0.1, 0.0, 0.05, 0.05, np.nan])
    # batched: any leading shape
    assert hm.height_at(np.zeros((3, 4, 2))).shape == (3, 4)


def test_from_flat_matches_row_major_and_rejects_bad_sizes() -> None:
    data = np.arange(6.0)
    hm = HeightMap.from_flat(data, rows=2, cols=3, origin_x=0.0, origin_y=0.0, resolution=1.0)
    assert hm.height_at(np.array([2.0, 1.0])) == 5.0  # row 1 (y = 1), column 2 (x = 2)
    with pytest.raises(ValueError, match="values for"):
        HeightMap.from_flat(data, rows=2, cols=2, origin_x=0.0, origin_y=0.0, resolution=1.0)
    with pytest.raises(ValueError, match="resolution"):
        HeightMap(np.zeros((2, 2)), 0.0, 0.0, 0.0)


def test_a_target_in_a_gap_moves_to_the_nearest_flat_cell() -> None:
    h, x0, y0 = grid()
    h[:, 50:61] = np.nan  # a gap 0.2 m wide: x in [0.0, 0.2]
    cfg = TerrainConfig(foot_radius=0.04, max_height_difference=0.02, max_shift=0.4)
    terrain = Terrain(HeightMap(h, x0, y0, RES), cfg)
    # flat cells need the footprint (2 cells) clear of the gap: x <= -0.06 or x >= 0.26
    near_back, near_front = np.array([0.03, 0.1]), np.array([0.17, -0.1])
    p = terrain.place(np.stack([near_back, near_front, np.array([-0.5, 0.0])]))
    np.testing.assert_allclose(p.xy[0], [-0.06, 0.1], atol=1e-9)
    np.testing.assert_allclose(p.xy[1], [0.26, -0.1], atol=1e-9)
    np.testing.assert_allclose(p.xy[2], [-0.5, 0.0])  # already flat: untouched
    assert p.moved.tolist() == [True, True, False] and p.placed.all()
    np.testing.assert_allclose(p.height, 0.0)


def test_nearest_flat_cell_agrees_with_a_brute_force_search() -> None:
    rng = np.random.default_rng(3)
    h = rng.uniform(0.0, 0.02, (40, 60))
    h[rng.uniform(size=h.shape) < 0.15] = np.nan
    hm = HeightMap(h, 0.0, 0.0, RES)
    cfg = TerrainConfig(foot_radius=0.02, max_height_difference=0.015, max_shift=0.3)
    terrain = Terrain(hm, cfg)
    flat = flat_cells(hm, cfg.foot_radius, cfg.max_height_difference)
    ii, jj = np.nonzero(flat)
    centres = hm.cell_centre(ii, jj)
    xy = rng.uniform([0.0, 0.0], [59 * RES, 39 * RES], (200, 2))
    p = terrain.place(xy)
    slack = np.sqrt(2.0) * RES  # the table is built for cell centres
    for k in range(len(xy)):
        d = np.linalg.norm(centres - xy[k], axis=1)
        i, j, _ = hm.cell_of(xy[k])
        if flat[i, j]:
            np.testing.assert_allclose(p.xy[k], xy[k])
        elif d.min() <= cfg.max_shift - RES:
            assert p.moved[k] and np.linalg.norm(p.xy[k] - xy[k]) <= d.min() + slack + 1e-12
            assert flat[hm.cell_of(p.xy[k])[:2]]
        elif d.min() > cfg.max_shift + RES:
            assert not p.placed[k]


def test_a_steep_edge_is_not_flat_and_targets_on_it_move_off() -> None:
    h, x0, y0 = grid()
    h[:, 55:] = 0.15  # a 15 cm riser at x = 0.1 m
    cfg = TerrainConfig(foot_radius=0.06, max_height_difference=0.05)
    terrain = Terrain(HeightMap(h, x0, y0, RES), cfg)
    # the footprint (3 cells) straddles the riser for x in [0.04, 0.14]
    p = terrain.place(np.array([[0.05, 0.0], [0.13, 0.0]]))
    np.testing.assert_allclose(p.xy[:, 0], [0.02, 0.16], atol=1e-9)
    np.testing.assert_allclose(p.height, [0.0, 0.15])
    # a gentle ramp (1 cm per cell over the footprint: 6 cm > 5 cm) vs (0.5 cm: 3 cm) flat
    ramp = np.tile(np.arange(101) * 0.01, (51, 1))
    assert not flat_cells(HeightMap(ramp, x0, y0, RES), 0.06, 0.05)[25, 50]
    assert flat_cells(HeightMap(ramp / 2, x0, y0, RES), 0.06, 0.05)[25, 50]


def test_targets_off_the_grid_or_with_no_flat_cell_in_reach_stay() -> None:
    h = np.full((51, 101), np.nan)
    terrain = Terrain(HeightMap(h, -1.0, -0.5, RES), TerrainConfig(max_shift=0.2))
    p = terrain.place(np.array([[0.0, 0.0], [9.0, 9.0]]))
    np.testing.assert_allclose(p.xy, [[0.0, 0.0], [9.0, 9.0]])
    assert not p.placed.any() and not p.moved.any() and np.isnan(p.height).all()


def test_every_placement_reports_the_height_of_the_cell_it_ends_on() -> None:
    """Batches with and without a moved target (the second skips the search for a cell):
    each target's height is the map's at its final xy, NaN off the grid or in a gap."""
    rng = np.random.default_rng(3)
    h, x0, y0 = grid()
    h[:, 40:45] = np.nan  # a gap
    h[:, 70:] = 0.08  # a step
    terrain = Terrain(HeightMap(h, x0, y0, RES), TerrainConfig(max_shift=0.1))
    moved_batches = 0
    for _ in range(200):
        xy = rng.uniform([-1.2, -0.7], [1.2, 0.7], size=(int(rng.integers(1, 4)), 2))
        p = terrain.place(xy)
        moved_batches += bool(p.moved.any())
        np.testing.assert_array_equal(p.height, terrain.map.height_at(p.xy))
        np.testing.assert_array_equal(p.xy[~p.moved], xy[~p.moved])
    assert 0 < moved_batches < 200  # both paths taken


def test_place_on_terrain_sets_swing_elevation_and_keeps_the_planner_plan() -> None:
    h, x0, y0 = grid()
    h[:, :] = 0.07  # a raised platform everywhere
    terrain = Terrain(HeightMap(h, x0, y0, RES))
    planner = FootstepPlanner(PlannerConfig(measured_height=False), batch=2)
    gait = gait_state(np.zeros(2), 0.35)
    feet = np.tile(np.array([[0.0, -0.12, 0.0], [0.0, 0.12, 0.0]]), (2, 1, 1))
    feet[1] += [5.0, 0.0, 0.0]  # robot 1 is off the map: flat ground at its support height
    com = np.array([[0.0, 0.0, 0.6], [5.0, 0.0, 0.6]])
    plan = planner.update(gait, com, np.zeros((2, 3)), feet, np.array([[1.0, 0.0], [1.0, 0.0]]))
    before = plan.targets.copy()
    placed, placement = place_on_terrain(plan, gait.swing_foot, terrain)
    assert placement is not None
    swing = gait.swing_foot[0]  # step 0: the left foot swings
    assert placed.targets[0, swing, 2] == pytest.approx(0.07)
    assert placed.targets[1, swing, 2] == pytest.approx(0.0)
    np.testing.assert_allclose(placed.targets[:, 1 - swing], before[:, 1 - swing])  # stance untouched
    np.testing.assert_allclose(plan.targets, before)  # the planner's own state is not modified
    same, none = place_on_terrain(plan, gait.swing_foot, None)
    assert same is plan and none is None
