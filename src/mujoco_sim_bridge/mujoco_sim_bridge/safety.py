"""Fall detection with the paper's termination limits (pure numpy)."""

from __future__ import annotations

import numpy as np

TILT_LIMIT = 0.7  # |projected gravity x or y| at or above this is a fall
MIN_BASE_HEIGHT = 0.3  # m above the ground under the base


def projected_gravity(quat: np.ndarray) -> np.ndarray:
    """Gravity direction (0, 0, -1) in the base frame, (3,); quat (4,) w x y z world<-base.

    Equals R^T (0, 0, -1): minus the third row of R.
    """
    w, x, y, z = (float(v) for v in quat)
    return -np.array([2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)])


def fall_reason(quat: np.ndarray, base_height: float) -> str:
    """'' when upright, else why the robot counts as fallen."""
    g = projected_gravity(quat)
    if abs(g[0]) >= TILT_LIMIT or abs(g[1]) >= TILT_LIMIT:
        return f"fallen: tilt (projected gravity x {g[0]:.2f}, y {g[1]:.2f})"
    if base_height < MIN_BASE_HEIGHT:
        return f"fallen: base height {base_height:.3f} m < {MIN_BASE_HEIGHT} m"
    return ""
