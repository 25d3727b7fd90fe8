"""Pure replay timing (bag time <-> wall time) and topic choice of the player."""

from __future__ import annotations

import pytest

from humanoid_common.bag_io import BagError, BagTopic
from humanoid_common.bag_play import choose_topics
from humanoid_common.bag_schedule import Schedule, clock_period_ns, next_wakeup_ns, split_ns, validate_rate

S = 1_000_000_000


def test_rate_one_keeps_the_recorded_spacing() -> None:
    sched = Schedule(bag_start_ns=10 * S, wall_start_ns=500, rate=1.0)
    assert sched.wall_due(10 * S) == 500
    assert sched.wall_due(10 * S + 250_000_000) == 500 + 250_000_000


@pytest.mark.parametrize(("rate", "wall_offset"), [(2.0, S // 2), (0.5, 2 * S), (4.0, S // 4)])
def test_rate_factor_scales_wall_time(rate: float, wall_offset: int) -> None:
    sched = Schedule(bag_start_ns=7 * S, wall_start_ns=0, rate=rate)
    assert sched.wall_due(8 * S) == wall_offset
    # /clock runs at bag time: one bag second per wall_offset of wall time.
    assert sched.bag_time(wall_offset) == 8 * S


def test_bag_time_never_precedes_the_first_message() -> None:
    sched = Schedule(bag_start_ns=3 * S, wall_start_ns=S, rate=1.0)
    assert sched.bag_time(0) == 3 * S


@pytest.mark.parametrize("rate", [0.0, -1.0, float("nan"), float("inf"), "fast"])
def test_bad_rates_are_refused_by_name(rate: object) -> None:
    with pytest.raises(ValueError, match="rate"):
        validate_rate(rate)  # type: ignore[arg-type]
    if isinstance(rate, float):
        with pytest.raises(ValueError, match="rate"):
            Schedule(0, 0, rate)


def test_clock_period_and_wakeup() -> None:
    assert clock_period_ns(100.0) == 10_000_000
    assert next_wakeup_ns(50, None) == 50
    assert next_wakeup_ns(50, 20) == 20
    assert split_ns(3 * S + 7) == (3, 7)
    with pytest.raises(ValueError, match="clock rate"):
        clock_period_ns(0.0)


BAG = {n: BagTopic(n, "std_msgs/msg/String", 1, ()) for n in ("/clock", "/cmd_vel", "/joint_states")}


def test_choose_topics_filters_accepts_relative_names_and_drops_recorded_clock() -> None:
    assert choose_topics(BAG, None, clock=True) == ["/cmd_vel", "/joint_states"]
    assert choose_topics(BAG, None, clock=False) == ["/clock", "/cmd_vel", "/joint_states"]
    assert choose_topics(BAG, ["joint_states"], clock=True) == ["/joint_states"]


def test_choose_topics_names_unknown_topics() -> None:
    with pytest.raises(BagError, match=r"\['odom'\] not in the bag; it has"):
        choose_topics(BAG, ["odom", "cmd_vel"], clock=True)
