"""Where the robot model and parameter files live.

Order: $HUMANOID_CONFIG_DIR, the source tree's config/ (a checkout or an editable
run), then the installed share/humanoid_common/config (colcon install, `ros2 run`).
"""

from __future__ import annotations

import os
from pathlib import Path

_SOURCE_CONFIG = Path(__file__).resolve().parents[3] / "config"


def config_dir() -> Path:
    """Return the folder holding mit_humanoid.xml, robot.yaml and the node parameter files."""
    override = os.environ.get("HUMANOID_CONFIG_DIR")
    if override:
        return Path(override)
    if (_SOURCE_CONFIG / "robot.yaml").is_file():
        return _SOURCE_CONFIG
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("humanoid_common")) / "config"
    except (ImportError, LookupError, ValueError):
        return _SOURCE_CONFIG


def config_file(name: str) -> Path:
    """Return config_dir()/name, raising FileNotFoundError that names the path if it is absent."""
    path = config_dir() / name
    if not path.is_file():
        raise FileNotFoundError(f"config file not found: {path}")
    return path
