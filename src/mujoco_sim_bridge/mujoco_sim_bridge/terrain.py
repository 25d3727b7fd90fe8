"""Terrain generation (pure numpy) and its insertion into an MJCF as a MuJoCo height field.

The training environment imports these functions so simulation and training see the same
ground. Grid convention (the contract's height map, humanoid_common.contract):
heights[i, j] is the terrain height (m) at x = origin_x + j * resolution,
y = origin_y + i * resolution; rows run along y, columns along x. A MuJoCo height field
uses the same layout (row index along +y, column index along +x, vertices at the cell
centres), so the grid maps one to one onto hfield vertices.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

TERRAIN_KINDS = ("flat", "rough", "gaps")
TERRAIN_NAME = "terrain"
# Thickness of the height field's solid base below its lowest point (m); MuJoCo needs > 0.
_HFIELD_BASE = 0.1
# Elevation range used when the grid is flat, since MuJoCo requires a positive range (m).
_MIN_ELEVATION = 1e-3


@dataclass(frozen=True)
class TerrainConfig:
    """Terrain parameters (config/mujoco_sim_bridge.yaml, `terrain.*`). Lengths in m.

    rough: heights uniform in [0, rough_height], drawn with `seed`.
    gaps: strips across the whole width (constant x ranges), the first starting at
    x = gap_start, each gap_width wide, repeating every gap_spacing (start to start),
    gap_depth deep. Both keep a flat disc of radius flat_radius around the origin so the
    robot starts on level ground. Beyond the grid the ground is the MJCF's floor plane at
    the grid's lowest height (for gaps: a drop of gap_depth at the grid's edge).
    """

    kind: str = "flat"
    origin_x: float = -2.0
    origin_y: float = -2.0
    length: float = 8.0  # along x
    width: float = 4.0  # along y
    resolution: float = 0.05
    seed: int = 0
    rough_height: float = 0.03
    flat_radius: float = 0.5
    gap_start: float = 0.6
    gap_width: float = 0.1
    gap_spacing: float = 0.5
    gap_depth: float = 0.5

    def __post_init__(self) -> None:
        if self.kind not in TERRAIN_KINDS:
            raise ValueError(f"terrain.kind {self.kind!r} not in {TERRAIN_KINDS}")
        for name in ("length", "width", "resolution", "gap_width", "gap_spacing", "gap_depth"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"terrain.{name} must be > 0 (got {getattr(self, name)})")
        if self.rough_height < 0.0 or self.flat_radius < 0.0:
            raise ValueError("terrain.rough_height and terrain.flat_radius must be >= 0")
        if self.gap_spacing <= self.gap_width:
            raise ValueError(
                f"terrain.gap_spacing ({self.gap_spacing}) must exceed terrain.gap_width ({self.gap_width})"
            )
        if self.length < 2 * self.resolution or self.width < 2 * self.resolution:
            raise ValueError("terrain.length and terrain.width must span at least two cells")


@dataclass(frozen=True)
class Terrain:
    """A generated grid. heights: (ny, nx) m, gaps at -gap_depth; gap: (ny, nx) bool."""

    heights: np.ndarray
    gap: np.ndarray
    origin_x: float
    origin_y: float
    resolution: float

    @property
    def shape(self) -> tuple[int, int]:
        return self.heights.shape  # type: ignore[return-value]

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """x (nx,) and y (ny,) coordinates of the cell centres, m."""
        ny, nx = self.shape
        return self.origin_x + self.resolution * np.arange(nx), self.origin_y + self.resolution * np.arange(ny)

    def height_map(self) -> np.ndarray:
        """The contract's height map: float32 (ny, nx), NaN where there is no ground (a gap)."""
        out = self.heights.astype(np.float32)
        out[self.gap] = np.nan
        return out

    def height_at(self, x: float, y: float) -> float:
        """Height of the nearest cell (m); outside the grid, the floor plane's height (its lowest point)."""
        ny, nx = self.shape
        j = round((x - self.origin_x) / self.resolution)
        i = round((y - self.origin_y) / self.resolution)
        if 0 <= i < ny and 0 <= j < nx:
            return float(self.heights[i, j])
        return float(self.heights.min())  # add_terrain_to_spec moves the plane there


def grid_shape(config: TerrainConfig) -> tuple[int, int]:
    """(ny, nx): cells needed to cover width x length at the resolution (vertices included)."""
    nx = round(config.length / config.resolution) + 1
    ny = round(config.width / config.resolution) + 1
    return ny, nx


def gap_mask_x(x: np.ndarray, config: TerrainConfig) -> np.ndarray:
    """True where x (m) lies in a gap: x - gap_start mod gap_spacing < gap_width, x >= gap_start."""
    offset = x - config.gap_start
    return (offset >= 0.0) & (np.mod(offset, config.gap_spacing) < config.gap_width - 1e-9)


def generate_terrain(config: TerrainConfig) -> Terrain:
    """Generate the grid for config (deterministic for a given seed)."""
    ny, nx = grid_shape(config)
    x = config.origin_x + config.resolution * np.arange(nx)
    y = config.origin_y + config.resolution * np.arange(ny)
    xx, yy = np.meshgrid(x, y)  # (ny, nx), rows along y
    heights = np.zeros((ny, nx))
    gap = np.zeros((ny, nx), dtype=bool)
    if config.kind == "rough":
        rng = np.random.default_rng(config.seed)
        heights = rng.uniform(0.0, config.rough_height, size=(ny, nx))
    elif config.kind == "gaps":
        gap = np.broadcast_to(gap_mask_x(x, config), (ny, nx)).copy()
    # the start area stays level so the harness pose touches the ground everywhere
    start = np.hypot(xx, yy) <= config.flat_radius
    heights[start] = 0.0
    gap[start] = False
    heights[gap] = -config.gap_depth
    return Terrain(heights, gap, config.origin_x, config.origin_y, config.resolution)


def add_terrain_to_spec(spec: mujoco.MjSpec, terrain: Terrain, floor_geom: str = "floor") -> None:
    """Add terrain to spec as a height field; the MJCF's floor plane is lowered to its bottom.

    A perfectly flat grid adds nothing (the plane is the same ground and cheaper).
    The plane stays so the ground continues beyond the grid and under the gaps.
    """
    low, high = float(terrain.heights.min()), float(terrain.heights.max())
    if high - low <= 0.0 and low == 0.0:
        return
    elevation = max(high - low, _MIN_ELEVATION)
    ny, nx = terrain.shape
    # MuJoCo hfield size: (x half-extent, y half-extent, elevation range, base thickness)
    half_x, half_y = 0.5 * (nx - 1) * terrain.resolution, 0.5 * (ny - 1) * terrain.resolution
    normalised = (terrain.heights - low) / elevation
    spec.add_hfield(
        name=TERRAIN_NAME, size=[half_x, half_y, elevation, _HFIELD_BASE], nrow=ny, ncol=nx,
        userdata=normalised.ravel().tolist(),
    )
    floor = spec.geom(floor_geom)
    centre = [terrain.origin_x + half_x, terrain.origin_y + half_y, low]
    spec.worldbody.add_geom(
        name=TERRAIN_NAME, type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname=TERRAIN_NAME, pos=centre,
        contype=floor.contype, conaffinity=floor.conaffinity, condim=floor.condim,
        friction=floor.friction, material=floor.material,
    )
    floor.pos = [floor.pos[0], floor.pos[1], low]
