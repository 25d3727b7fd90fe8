"""Terrain under the desired steps (paper Sec. V-A-4): elevation from a height map, and
targets that fall into a gap or onto a steep edge moved to the nearest flat cell.

Pure numpy, no ROS: the node decodes the contract's height map message
(std_msgs/Float32MultiArray, humanoid_common.contract) into a HeightMap.

Grid convention (the contract's): heights[i, j] is the terrain height (m) of the cell
whose centre is at x = origin_x + j * resolution, y = origin_y + i * resolution (rows
along y, columns along x), in the odom/world frame. NaN marks no ground (a gap).

Choices (the paper says only "adjust it to the closest flat ground using heightmap data"):
- Height under a point: the nearest cell's height (the simulator's own lookup).
- A cell is flat when the foot's footprint, a disc of radius foot_radius around it, holds
  no gap and its max - min height is at most max_height_difference. Near the grid border
  the footprint sees the border cells repeated (the terrain is assumed to continue).
- Nearest flat cell: the flat cell whose centre is closest (Euclidean, horizontal) to the
  centre of the target's cell, within max_shift; precomputed once per map as a table, so a
  batch of targets costs one lookup each. A target with no flat cell that near is left
  where it is (reported as not placed), so a big gap never teleports a step across the map.
- Outside the grid the terrain is unknown: the target is kept and the caller's fallback
  height (the support foot's, i.e. flat ground) is used.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from lip_footstep_planner.planner import StepPlan


@dataclass(frozen=True)
class HeightMap:
    """A terrain grid. heights (ny, nx) m, NaN = gap; origin (x0, y0) = centre of cell (0, 0), m."""

    heights: np.ndarray
    origin_x: float
    origin_y: float
    resolution: float  # m per cell, both axes

    def __post_init__(self) -> None:
        heights = np.asarray(self.heights, dtype=float)
        if heights.ndim != 2 or min(heights.shape) < 1:
            raise ValueError(f"height map heights must be a non-empty 2D grid, got shape {heights.shape}")
        if not (np.isfinite(self.resolution) and self.resolution > 0.0):
            raise ValueError(f"height map resolution must be positive, got {self.resolution}")
        if not (np.isfinite(self.origin_x) and np.isfinite(self.origin_y)):
            raise ValueError("height map origin must be finite")
        if np.isinf(heights).any():
            raise ValueError("height map heights must be finite or NaN (gap)")
        object.__setattr__(self, "heights", heights)

    @classmethod
    def from_flat(
        cls, data: np.ndarray, rows: int, cols: int, origin_x: float, origin_y: float, resolution: float
    ) -> HeightMap:
        """From row-major data of length rows * cols (the message's data array)."""
        data = np.asarray(data, dtype=float).ravel()
        if data.size != rows * cols:
            raise ValueError(f"height map has {data.size} values for {rows} x {cols} cells")
        return cls(data.reshape(rows, cols), origin_x, origin_y, resolution)

    @property
    def shape(self) -> tuple[int, int]:
        return self.heights.shape  # type: ignore[return-value]

    def cell_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nearest cell (i, j) of points xy (..., 2) and whether it lies on the grid (...)."""
        xy = np.asarray(xy, dtype=float)
        j = np.rint((xy[..., 0] - self.origin_x) / self.resolution)
        i = np.rint((xy[..., 1] - self.origin_y) / self.resolution)
        ny, nx = self.shape
        inside = (i >= 0) & (i < ny) & (j >= 0) & (j < nx) & np.isfinite(i) & np.isfinite(j)
        return np.where(inside, i, 0).astype(np.int64), np.where(inside, j, 0).astype(np.int64), inside

    def cell_centre(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """(..., 2) centre of cells (i, j), m."""
        return np.stack([self.origin_x + j * self.resolution, self.origin_y + i * self.resolution], -1)

    def height_at(self, xy: np.ndarray) -> np.ndarray:
        """Terrain height (...) under points xy (..., 2), m: the nearest cell; NaN in a gap or off the grid."""
        return self.cell_heights(*self.cell_of(xy))

    def cell_heights(self, i: np.ndarray, j: np.ndarray, inside: np.ndarray) -> np.ndarray:
        """Heights of cells (i, j) as cell_of gives them; NaN where not inside (or a gap)."""
        return np.where(inside, self.heights[i, j], np.nan)


def disc_offsets(radius: float, resolution: float) -> np.ndarray:
    """(K, 2) integer cell offsets (di, dj) within `radius` m, sorted by distance (the centre first)."""
    k = int(np.floor(radius / resolution + 1e-9))
    di, dj = np.meshgrid(np.arange(-k, k + 1), np.arange(-k, k + 1), indexing="ij")
    offsets = np.stack([di.ravel(), dj.ravel()], -1)
    dist = np.hypot(offsets[:, 0], offsets[:, 1]) * resolution
    keep = dist <= radius + 1e-9
    return offsets[keep][np.argsort(dist[keep], kind="stable")]


def flat_cells(height_map: HeightMap, foot_radius: float, max_height_difference: float) -> np.ndarray:
    """(ny, nx) bool: no gap in the footprint disc and max - min height <= max_height_difference."""
    h = height_map.heights
    k = int(np.floor(foot_radius / height_map.resolution + 1e-9))
    padded = np.pad(h, k, mode="edge")
    gap = np.isnan(padded)
    high = np.where(gap, -np.inf, padded)
    low = np.where(gap, np.inf, padded)
    ny, nx = h.shape
    any_gap = np.zeros((ny, nx), bool)
    top = np.full((ny, nx), -np.inf)
    bottom = np.full((ny, nx), np.inf)
    for di, dj in disc_offsets(foot_radius, height_map.resolution):
        window = (slice(k + di, k + di + ny), slice(k + dj, k + dj + nx))
        any_gap |= gap[window]
        top = np.maximum(top, high[window])
        bottom = np.minimum(bottom, low[window])
    return ~any_gap & (top - bottom <= max_height_difference)


@dataclass(frozen=True)
class TerrainConfig:
    """How targets are placed on the terrain (defaults: the MIT Humanoid's line foot)."""

    foot_radius: float = 0.08  # m, footprint disc (the foot is 0.15 m toe to heel)
    max_height_difference: float = 0.05  # m, max - min over the footprint for a flat cell
    max_shift: float = 0.4  # m, farthest a target is moved to find a flat cell

    def __post_init__(self) -> None:
        for name in ("foot_radius", "max_height_difference", "max_shift"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"terrain {name} must be finite and >= 0, got {value}")


@dataclass(frozen=True)
class Placement:
    """Targets on the terrain, shapes (batch, ...)."""

    xy: np.ndarray  # (batch, 2) placed horizontal position, m
    height: np.ndarray  # (batch,) terrain height there, NaN where unknown (off the grid)
    moved: np.ndarray  # (batch,) bool: moved to a flat cell
    placed: np.ndarray  # (batch,) bool: on a flat cell (already, or after the move)


def flat_in_box(flat: np.ndarray, k: int) -> np.ndarray:
    """(ny, nx) bool: some flat cell within the (2k+1) x (2k+1) box around each cell (a summed-area table)."""
    ny, nx = flat.shape
    table = np.zeros((ny + 2 * k + 1, nx + 2 * k + 1), dtype=np.int64)
    table[1:, 1:] = np.pad(flat.astype(np.int64), k).cumsum(0).cumsum(1)
    n = 2 * k + 1
    counts = table[n:, n:] - table[:-n, n:] - table[n:, :-n] + table[:-n, :-n]
    return counts > 0


def nearest_flat_cells(flat: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(ny, nx, 2) int: for every cell the (i, j) of the flat cell nearest its centre among
    `offsets` (sorted by distance, see disc_offsets); the cell itself when flat, -1 when none.

    Loops over the offsets in distance order, each step vectorised over the cells still
    unresolved, so the cost is about (non-flat cells) x (offsets up to their nearest flat cell).
    """
    ny, nx = flat.shape
    out = np.full((ny, nx, 2), -1, dtype=np.int64)
    k = int(np.abs(offsets).max()) if len(offsets) else 0
    todo_i, todo_j = np.nonzero(flat_in_box(flat, k))  # cells with no flat cell in reach are skipped
    for di, dj in offsets:
        ci, cj = todo_i + di, todo_j + dj
        hit = (ci >= 0) & (ci < ny) & (cj >= 0) & (cj < nx)
        hit[hit] = flat[ci[hit], cj[hit]]
        out[todo_i[hit], todo_j[hit]] = np.stack([ci[hit], cj[hit]], -1)
        todo_i, todo_j = todo_i[~hit], todo_j[~hit]
        if todo_i.size == 0:
            break
    return out


class Terrain:
    """A height map with its flat-cell mask and nearest-flat-cell table precomputed (once per map).

    The table is built for cell centres, so a moved target lands on a flat cell at most
    sqrt(2) * resolution farther than the exact nearest one (0.03 m at 2 cm).
    """

    def __init__(self, height_map: HeightMap, config: TerrainConfig | None = None) -> None:
        self.map = height_map
        self.config = config or TerrainConfig()
        self.flat = flat_cells(height_map, self.config.foot_radius, self.config.max_height_difference)
        self.nearest = nearest_flat_cells(self.flat, disc_offsets(self.config.max_shift, height_map.resolution))

    def place(self, xy: np.ndarray) -> Placement:
        """Move targets xy (batch, 2) that are not on a flat cell to the nearest flat cell centre."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        i, j, inside = self.map.cell_of(xy)
        on_flat = inside & self.flat[i, j]
        best = self.nearest[i, j]  # (batch, 2)
        moved = inside & ~on_flat & (best[:, 0] >= 0)
        if not moved.any():  # the usual tick: the cells found above give the heights (planner's hot path)
            return Placement(xy=xy.copy(), height=self.map.cell_heights(i, j, inside), moved=moved, placed=on_flat)
        out = np.where(moved[:, None], self.map.cell_centre(best[:, 0], best[:, 1]), xy)
        return Placement(xy=out, height=self.map.height_at(out), moved=moved, placed=on_flat | moved)


def place_on_terrain(
    plan: StepPlan, swing_foot: np.ndarray, terrain: Terrain | None
) -> tuple[StepPlan, Placement | None]:
    """The plan with each swing target on the terrain (a copy; the planner's own plan is untouched).

    swing_foot (batch,) 0 right / 1 left. The swing target's xy moves to the nearest flat
    cell when needed and its z becomes the terrain height; off the grid the planner's z
    (the support foot's height) is kept. The stance target (the support foot) is unchanged.
    The move happens after the planner's min_separation / max_step_length constraint: a foot
    must land on ground, so the terrain wins.
    """
    if terrain is None:
        return plan, None
    rows = np.arange(len(swing_foot))
    targets = plan.targets.copy()
    swing = targets[rows, swing_foot]  # (batch, 3)
    placement = terrain.place(swing[:, :2])
    swing[:, :2] = placement.xy
    swing[:, 2] = np.where(np.isfinite(placement.height), placement.height, swing[:, 2])
    targets[rows, swing_foot] = swing
    return dataclasses.replace(plan, targets=targets), placement
