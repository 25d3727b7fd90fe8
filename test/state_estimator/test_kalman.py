"""The linear KF on its own: model matrices, noise scaling, covariance repair, resets, inputs."""

from __future__ import annotations

import numpy as np
import pytest

from humanoid_common.robot import load_robot_config
from state_estimator.estimator import BaseStateEstimator, base_height_above_stance
from state_estimator.kalman import (
    KalmanConfig,
    LinearKalmanFilter,
    kalman_config_from_dict,
    measurement_matrix,
    measurement_noise,
    process_noise,
    repair_covariance,
    transition,
    world_acceleration,
)
from state_estimator.kinematics import LegKinematics

ROBOT = load_robot_config()
FEET_REL = np.array([[0.0, -0.125, -0.6], [0.0, 0.125, -0.6]])  # m, world axes


def _filter() -> LinearKalmanFilter:
    kf = LinearKalmanFilter()
    kf.initialise(FEET_REL, np.ones(2), np.zeros(2))
    return kf


def test_transition_integrates_constant_acceleration_exactly() -> None:
    a_mat, b_mat = transition(0.01)
    x = np.zeros(12)
    x[3:6] = [1.0, 0.0, 0.0]
    for _ in range(100):  # 1 s at 1 m/s plus 0.5 m/s^2 along y
        x = a_mat @ x + b_mat @ np.array([0.0, 0.5, 0.0])
    np.testing.assert_allclose(x[0:3], [1.0, 0.25, 0.0], atol=1e-12)
    np.testing.assert_allclose(x[3:6], [1.0, 0.5, 0.0], atol=1e-12)


def test_measurement_matrix_rows() -> None:
    x = np.arange(12.0)  # p_b = 0..2, v_b = 3..5, p_r = 6..8, p_l = 9..11
    y = measurement_matrix() @ x
    np.testing.assert_allclose(y[0:3], x[0:3] - x[6:9])
    np.testing.assert_allclose(y[3:6], x[0:3] - x[9:12])
    np.testing.assert_allclose(y[6:9], x[3:6])
    np.testing.assert_allclose(y[9:12], x[3:6])
    np.testing.assert_allclose(y[12:14], [x[8], x[11]])


def test_accelerometer_at_rest_gives_zero_world_acceleration() -> None:
    assert np.allclose(world_acceleration(np.eye(3), np.array([0.0, 0.0, 9.81])), 0.0)


def test_noise_matches_the_cheetah_reference_at_500_hz_and_keeps_information_at_1_khz() -> None:
    cfg = KalmanConfig()
    trust = np.array([1.0, 0.0])
    q = process_noise(0.002, trust, cfg)
    assert q[0] == pytest.approx(0.002 / 20 * 0.02)
    assert q[3] == pytest.approx(0.002 * 9.8 / 20 * 0.02)
    assert q[6] == pytest.approx(0.002 * 0.002)  # trusted right foot
    assert q[9] == pytest.approx(0.002 * 0.002 * 101)  # swinging left foot
    r = measurement_noise(0.002, trust, cfg)
    np.testing.assert_allclose(r[[0, 3]], 0.001)  # positions never inflated
    assert r[6] == pytest.approx(0.1) and r[9] == pytest.approx(0.1 * 101)
    assert r[12] == pytest.approx(0.001) and r[13] == pytest.approx(0.001 * 101)
    # R dt constant: twice the samples, each half as informative
    np.testing.assert_allclose(measurement_noise(0.001, trust, cfg), 2 * r)


def test_config_rejects_unknown_and_non_positive_values() -> None:
    with pytest.raises(ValueError, match="sensor_velocty"):
        kalman_config_from_dict({"sensor_velocty": 0.1})
    with pytest.raises(ValueError, match="sensor_height"):
        KalmanConfig(sensor_height=0.0)


def test_standing_still_converges_and_keeps_feet_on_the_ground() -> None:
    kf = _filter()
    for _ in range(500):
        status = kf.step(0.002, np.zeros(3), FEET_REL, np.zeros((2, 3)), np.ones(2), np.zeros(2))
        assert status == "ok"
    np.testing.assert_allclose(kf.x[0:3], [0.0, 0.0, 0.6], atol=1e-9)
    np.testing.assert_allclose(kf.x[3:6], 0.0, atol=1e-9)
    np.testing.assert_allclose(kf.P, kf.P.T, atol=0.0)  # symmetrised every step
    assert np.all(np.linalg.eigvalsh(kf.P) > 0)


def test_repair_floors_negative_eigenvalues_and_flags_non_finite() -> None:
    bad = np.diag([1.0, -1e-3, 2.0])
    fixed, status = repair_covariance(bad, 1e-9)
    assert status == "repaired"
    np.testing.assert_allclose(np.linalg.eigvalsh(fixed), [1e-9, 1.0, 2.0], atol=1e-12)
    good, status = repair_covariance(np.eye(3), 1e-9)
    assert status == "ok" and np.array_equal(good, np.eye(3))
    _, status = repair_covariance(np.full((3, 3), np.nan), 1e-9)
    assert status == "invalid"


def test_filter_repairs_lost_symmetry_and_definiteness_and_counts_them() -> None:
    kf = _filter()
    kf.P[0, 1] += 1e-6  # asymmetric (still positive definite once symmetrised)
    assert kf.check() == "repaired"
    assert kf.health.asymmetry_repairs == 1
    np.testing.assert_array_equal(kf.P, kf.P.T)
    kf.P[4, 4] = -0.5  # not positive definite
    assert kf.check() == "repaired"
    assert kf.health.definiteness_repairs == 1
    assert np.all(np.linalg.eigvalsh(kf.P) > 0)
    assert kf.check() == "ok"


@pytest.mark.filterwarnings("ignore:invalid value encountered")
def test_non_finite_covariance_resets_the_estimator() -> None:
    kin = LegKinematics(ROBOT.model_path, ROBOT.joint_names)
    est = BaseStateEstimator(kin)
    args = (np.array([1.0, 0, 0, 0]), np.zeros(3), np.array([0, 0, 9.81]), ROBOT.q_ref, np.zeros(10), np.ones(2))
    assert est.update(0.001, *args).status == "initialised"
    assert est.update(0.001, *args).status == "ok"
    est.filter.P[2, 2] = np.inf
    out = est.update(0.001, *args)
    assert out.status == "reset" and est.filter.health.resets == 1
    assert np.all(np.isfinite(est.filter.P)) and est.filter.initialised  # re-initialised from kinematics
    assert out.position[2] == pytest.approx(0.613, abs=0.005)


@pytest.mark.parametrize("bad", ["quat", "gyro", "accel", "q", "qd", "trust"])
def test_non_finite_inputs_are_rejected_by_name_and_leave_the_state_alone(bad: str) -> None:
    kin = LegKinematics(ROBOT.model_path, ROBOT.joint_names)
    est = BaseStateEstimator(kin)
    args = {"quat": np.array([1.0, 0, 0, 0]), "gyro": np.zeros(3), "accel": np.array([0, 0, 9.81]),
            "q": ROBOT.q_ref.copy(), "qd": np.zeros(10), "trust": np.ones(2)}
    est.update(0.001, **args)
    before = est.filter.x.copy()
    args[bad] = args[bad].copy()
    args[bad][1] = np.nan
    with pytest.raises(ValueError, match=bad):
        est.update(0.001, **args)
    np.testing.assert_array_equal(est.filter.x, before)
    with pytest.raises(ValueError, match="shape"):
        est.update(0.001, **{**args, bad: np.zeros(7)})


def test_base_height_above_the_stance_foot() -> None:
    assert base_height_above_stance(0.6, np.array([0.0, 0.1]), np.array([1.0, 0.0])) == pytest.approx(0.6)
    assert base_height_above_stance(0.6, np.array([0.0, 0.1]), np.array([0.5, 0.5])) == pytest.approx(0.55)
    assert base_height_above_stance(0.6, np.array([0.02, 0.1]), np.zeros(2)) == pytest.approx(0.58)  # lower foot


def test_propagate_integrates_the_imu_and_the_next_update_corrects_for_the_whole_interval() -> None:
    """propagate() is the KF time update alone: from rest, 4 samples of 2 ms with 1 m/s^2 of
    world x acceleration (specific force (1, 0, 9.81) at level attitude) give v = 0.008 m/s
    and p = a t^2 / 2 = 3.2e-5 m (piecewise-constant acceleration integrates exactly); P grows
    only by prediction. The update after them scales R to the 10 ms since the correction."""
    kin = LegKinematics(ROBOT.model_path, ROBOT.joint_names)
    est = BaseStateEstimator(kin)
    level, accel = np.array([1.0, 0, 0, 0]), np.array([1.0, 0.0, 9.81])
    assert not est.propagate(0.002, level, accel, np.ones(2))  # nothing to predict before the first update
    est.update(0.002, level, np.zeros(3), np.array([0, 0, 9.81]), ROBOT.q_ref, np.zeros(10), np.ones(2))
    x0, p0 = est.filter.x.copy(), est.filter.P.copy()
    for _ in range(4):
        assert est.propagate(0.002, level, accel, np.ones(2))
    assert est.filter.x[3] - x0[3] == pytest.approx(0.008, abs=1e-15)
    assert est.filter.x[0] - x0[0] == pytest.approx(0.5 * 1.0 * 0.008**2, abs=1e-15)
    np.testing.assert_array_equal(est.filter.x[6:], x0[6:])  # feet states: a random walk, not moved
    assert est.filter.P[3, 3] > p0[3, 3] and est.updates == 1 and est.propagations == 4
    # the correction: same as predicting the fifth sample and correcting with R at 10 ms
    reference = LinearKalmanFilter()
    reference.x, reference.P, reference.initialised = est.filter.x.copy(), est.filter.P.copy(), True
    est.update(0.002, level, np.zeros(3), accel, ROBOT.q_ref, np.zeros(10), np.ones(2))
    feet = kin.feet(ROBOT.q_ref, np.zeros(10), np.eye(3), np.zeros(3))
    reference.predict(0.002, np.array([1.0, 0.0, 0.0]), np.ones(2))
    reference.shift_feet(np.zeros((2, 3)))
    reference.correct(reference.measurements(feet.position, feet.velocity, np.ones(2), np.zeros(2)),
                      measurement_noise(0.01, np.ones(2), reference.cfg))
    np.testing.assert_allclose(est.filter.P, 0.5 * (reference.P + reference.P.T), rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(est.filter.x, reference.x, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="accel"):
        est.propagate(0.002, level, np.array([np.nan, 0.0, 9.81]), np.ones(2))
    with pytest.raises(ValueError, match="correction interval"):
        est.filter.step(0.01, np.zeros(3), FEET_REL, np.zeros((2, 3)), np.ones(2), np.zeros(2), 0.002)
