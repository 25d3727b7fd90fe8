"""Warnings throttled per kind."""

from __future__ import annotations

import pytest

from humanoid_common.throttle import KindThrottle


def test_each_kind_is_said_once_a_period_and_another_kind_is_not_hidden() -> None:
    throttle = KindThrottle(1.0)
    said = [(t, kind) for t, kind in ((0.0, "future"), (0.2, "future"), (0.3, "jump"), (0.9, "jump"),
                                      (1.0, "future"), (1.2, "jump"), (1.31, "jump")) if throttle.due(kind, t)]
    assert said == [(0.0, "future"), (0.3, "jump"), (1.0, "future"), (1.31, "jump")]
    with pytest.raises(ValueError, match="period"):
        KindThrottle(-1.0)
