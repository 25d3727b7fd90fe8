"""The publish counters the chain's nodes report on diagnostics (pure)."""

from __future__ import annotations

from humanoid_common.publish_counts import PublishCounts, Published, parse_published


def test_counts_and_last_stamps_round_trip_through_the_diagnostics_values() -> None:
    counts = PublishCounts(("desired_steps", "gait_phase"))
    counts.add("desired_steps", 1_000)
    counts.add("desired_steps", 2_000)
    counts.add("gait_phase", 2_000)
    values = counts.values()
    assert values["published/desired_steps"] == "2" and values["last_stamp/desired_steps"] == "2000"
    assert parse_published(values) == {"desired_steps": Published(2, 2_000), "gait_phase": Published(1, 2_000)}
    assert counts.line() == "desired_steps 2, gait_phase 1"


def test_a_topic_not_yet_published_reports_zero_and_other_statuses_carry_no_counts() -> None:
    assert parse_published(PublishCounts(("joint_targets",)).values()) == {"joint_targets": Published(0, 0)}
    assert parse_published({"state": "walking", "timeout": "0.1"}) == {}
