"""The demo report: estimator-against-ground-truth figures on made-up traces, the recording gaps."""

from __future__ import annotations

import numpy as np
import pytest

from humanoid_common.demo_report import estimator_errors, paired_by_stamp


def _rows(t: np.ndarray, x: np.ndarray, z: np.ndarray, vx: np.ndarray) -> np.ndarray:
    zeros = np.zeros_like(t)
    return np.stack([t, x, zeros, z, vx, zeros], axis=1)


def test_errors_of_a_straight_walk_against_hand_computed_values() -> None:
    t = np.arange(0.0, 2.0001, 0.01)
    truth = _rows(t, 0.5 * t, np.full_like(t, 0.62), np.full_like(t, 0.5))  # 1 m at 0.5 m/s
    # the estimate over-reads the speed by 5 % and the height by 2 mm
    est = _rows(t, 0.525 * t, np.full_like(t, 0.622), np.full_like(t, 0.525))
    out = estimator_errors(est, truth)
    assert out["estimator_height_rms"] == pytest.approx(0.002)
    assert out["estimator_velocity_rms"] == pytest.approx(0.025)
    assert out["estimator_xy_drift"] == pytest.approx(0.05)  # 1.05 m estimated for 1 m walked
    assert out["estimator_drift_per_m"] == pytest.approx(0.05)


def test_drift_per_metre_needs_half_a_metre_of_walking() -> None:
    t = np.arange(0.0, 1.0001, 0.01)
    truth = _rows(t, 0.1 * t, np.full_like(t, 0.62), np.zeros_like(t))
    out = estimator_errors(truth.copy(), truth)
    assert out["estimator_xy_drift"] == 0.0 and "estimator_drift_per_m" not in out


def test_pairing_keeps_only_common_stamps() -> None:
    gt = _rows(np.array([0.0, 0.01, 0.02]), np.zeros(3), np.zeros(3), np.zeros(3))
    est = _rows(np.array([0.01, 0.015, 0.02]), np.ones(3), np.zeros(3), np.zeros(3))
    e, g = paired_by_stamp(est, gt)
    np.testing.assert_allclose(e[:, 0], [0.01, 0.02])
    np.testing.assert_allclose(g[:, 0], [0.01, 0.02])


def test_the_report_lists_the_topics_the_recording_lost(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from humanoid_common.demo_report import gap_report

    bag = tmp_path / "bag"
    bag.mkdir()
    assert "not finalised" in gap_report(bag)[0]
    lines = ["/joint_targets: 1600 received, 0 missing by their stamps (period 10.0 ms, largest interval 10.4 ms)",
             "/odom: 1597 received, 3 missing by their stamps (period 10.0 ms, largest interval 40.1 ms)",
             "/sim/push: 1 received, too few to judge gaps"]
    gaps = "\n".join(lines).replace("\n", "\n      ")
    (bag / "metadata.yaml").write_text(f"rosbag2_bagfile_information:\n  custom_data:\n    gaps: |-\n      {gaps}\n")
    assert gap_report(bag) == [f"- {lines[1]}"]
    (bag / "metadata.yaml").write_text(f"rosbag2_bagfile_information:\n  custom_data:\n    gaps: '{lines[0]}'\n")
    assert gap_report(bag) == ["None: every message of the 1 stamped topics is in the bag, by their stamps."]
