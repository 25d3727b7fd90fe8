"""Where the committed policies live: policies/<name>/policy.pt of this package, in the
source tree or installed under share/rl_locomotion_policy. The one place that knows the
layout (the policy node's default, the evaluation, the walk demo's fallback)."""

from __future__ import annotations

from pathlib import Path

PACKAGE = "rl_locomotion_policy"
SOURCE_POLICIES = Path(__file__).resolve().parents[1] / "policies"
WALK = "walk"  # the policy the graph runs unless told otherwise
IN_TRAINING = "in_training"  # the latest checkpoint of a run still training, when one is committed


def policies_dir() -> Path:
    """The committed policies' folder: the source tree's, else the installed share's."""
    if SOURCE_POLICIES.is_dir():
        return SOURCE_POLICIES
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory(PACKAGE)) / "policies"
    except (ImportError, LookupError, ValueError):
        return SOURCE_POLICIES


def committed_policy(name: str = WALK) -> Path:
    """policies/<name>/policy.pt (which may not exist: no policy of that name committed)."""
    return policies_dir() / name / "policy.pt"
