"""The estimator against truth on a prescribed walk (MuJoCo kinematics generate the sensors).

The base bobs, sways, rolls, pitches and yaws while walking at (0.3, 0.05) m/s with
alternating single-support stance feet fixed on the ground; joint angles come from leg
IK on the same MJCF. Errors are measured after a 0.3 s start-up (the filter starts at
rest while the base already moves at 0.3 m/s).
"""

from __future__ import annotations

import numpy as np
import pytest

from humanoid_common.geometry import quat_to_matrix
from humanoid_common.robot import load_robot_config
from state_estimator.estimator import BaseStateEstimator, EstimatorConfig
from state_estimator.kinematics import LegKinematics
from state_estimator.synthetic import SyntheticWalk, WalkSpec, base_attitude, generate_walk
from state_estimator.trust import foot_trust

ROBOT = load_robot_config()
SETTLE = 0.3  # s


@pytest.fixture(scope="module")
def kin() -> LegKinematics:
    return LegKinematics(ROBOT.model_path, ROBOT.joint_names)


@pytest.fixture(scope="module")
def walk(kin: LegKinematics) -> SyntheticWalk:
    return generate_walk(WalkSpec(), kin, ROBOT.q_ref)


def run(kin: LegKinematics, walk: SyntheticWalk, dt: float, phase_shift: float = 0.0,
        contact_check: float = 0.05, correct_every: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run the estimator over the walk, correcting on every correct_every-th sample and only
    predicting on the others (what the node does between publishes); returns, at the
    corrected samples, velocity error (N, 3), height error (N,), foot position error of the
    trusted foot (N,) in m (NaN when no foot is trusted)."""
    est = BaseStateEstimator(kin, EstimatorConfig(contact_height_threshold=contact_check))
    v_err, h_err, f_err = [], [], []
    for i in range(len(walk.t)):
        phase = (walk.phase[i] + phase_shift) % 1.0
        trust = foot_trust(phase, phase < 0.5, phase >= 0.5)
        if i % correct_every and est.propagate(dt, walk.quat[i], walk.accel[i], trust):
            continue
        out = est.update(dt, walk.quat[i], walk.gyro[i], walk.accel[i], walk.q[i], walk.qd[i], trust)
        v_err.append(out.velocity - walk.base_velocity[i])
        h_err.append(out.position[2] - walk.base_position[i, 2])
        stance = int(np.argmax(out.trust))
        f_err.append(np.linalg.norm(out.feet_position[stance] - walk.feet_position[i, stance])
                     if out.trust[stance] > 0 else np.nan)
    return np.array(v_err), np.array(h_err), np.array(f_err)


def test_the_synthetic_sensors_are_consistent(walk: SyntheticWalk, kin: LegKinematics) -> None:
    """Checks of the generator itself: stance feet still and on the ground; the gyro is the
    derivative of the attitude; the leg IK reproduces the foot trajectories."""
    spec = WalkSpec()
    right_stance = walk.right_stance
    np.testing.assert_allclose(walk.feet_position[right_stance, 0, 2], 0.0, atol=1e-12)
    assert np.ptp(walk.feet_position[(walk.t > 0.01) & (walk.t < 0.34), 0, 0]) < 1e-12
    h, t = 1e-6, 0.4
    r_minus, _ = base_attitude(spec, t - h)
    r_plus, _ = base_attitude(spec, t + h)
    r_dot = (r_plus - r_minus) / (2 * h)
    rot, omega = base_attitude(spec, t)
    skew = rot.T @ r_dot  # R^T R' = [w]x
    np.testing.assert_allclose([skew[2, 1], skew[0, 2], skew[1, 0]], omega, atol=1e-6)
    i = 400
    p_body, _, _ = kin.body_frame(walk.q[i])
    rot = quat_to_matrix(walk.quat[i])
    expected = (walk.feet_position[i] - walk.base_position[i]) @ rot  # R^T (p_f - p_b)
    np.testing.assert_allclose(p_body, expected, atol=1e-9)


@pytest.mark.parametrize(("rate", "correct_every"), [(1000, 1), (500, 1), (500, 5)])
def test_velocity_and_height_track_the_truth_while_walking(kin: LegKinematics, walk: SyntheticWalk,
                                                           rate: int, correct_every: int) -> None:
    """At 1 kHz and 500 Hz samples, corrected on every sample or (500, 5) at 100 Hz with
    predictions between, as the node runs."""
    stride = 1000 // rate
    sub = SyntheticWalk(**{k: v[::stride] for k, v in walk.__dict__.items()})
    v_err, h_err, f_err = run(kin, sub, 1.0 / rate, correct_every=correct_every)
    after = sub.t[::correct_every] > SETTLE
    assert np.abs(v_err[after]).max() < 0.02, f"max velocity error {np.abs(v_err[after]).max(axis=0)} m/s"
    assert np.abs(h_err[after]).max() < 0.005, f"max height error {np.abs(h_err[after]).max()} m"
    assert np.nanmax(f_err[after]) < 0.01  # the trusted foot's state is where the foot is


def test_a_slipping_trusted_foot_biases_the_velocity_boundedly_and_the_error_recovers(kin: LegKinematics) -> None:
    slip = 0.1  # m/s forward, the whole right stance of step 2 (t in [0.7, 1.05) s)
    spec = WalkSpec(slip_step=2, slip_velocity=(slip, 0.0, 0.0))
    walk = generate_walk(spec, kin, ROBOT.q_ref)
    v_err, h_err, _ = run(kin, walk, spec.dt)
    during = (walk.t > 0.7) & (walk.t < 1.1)
    before = (walk.t > SETTLE) & (walk.t < 0.7)
    late = walk.t > 1.8
    # before the slip: on spec; during: the kinematics say the base moves slip m/s slower
    assert np.abs(v_err[before]).max() < 0.02
    worst = -v_err[during, 0].min()
    assert 0.5 * slip < worst < slip, f"slip bias {worst} m/s"  # grows while trusted, bounded by the slip speed
    assert np.abs(v_err[late]).max() < 0.02  # recovered a stride after the slip
    assert np.abs(h_err[walk.t > SETTLE]).max() < 0.005  # a horizontal slip does not move the height


def test_a_schedule_off_by_a_tenth_of_a_cycle_is_absorbed_by_the_ramps(kin: LegKinematics,
                                                                        walk: SyntheticWalk) -> None:
    v_err, h_err, _ = run(kin, walk, 0.001, phase_shift=0.1)  # 70 ms late
    after = walk.t > SETTLE
    assert np.abs(v_err[after]).max() < 0.02
    assert np.abs(h_err[after]).max() < 0.005


def test_a_swapped_schedule_is_grossly_wrong_and_the_contact_check_only_limits_it(
        kin: LegKinematics, walk: SyntheticWalk) -> None:
    """Trusting the swinging foot: its kinematic 'base velocity' is the base velocity minus
    the foot's, so the estimate is off by a large fraction of the foot speed. The kinematic
    contact check drops trust while that foot is high, which helps only a little: a wrong
    schedule cannot be corrected by the estimator; the planner's schedule must be right."""
    v_bad, h_bad, _ = run(kin, walk, 0.001, phase_shift=0.5, contact_check=0.0)
    v_check, _, _ = run(kin, walk, 0.001, phase_shift=0.5, contact_check=0.05)
    after = walk.t > SETTLE
    rms_bad = np.sqrt(np.mean(v_bad[after] ** 2))
    rms_check = np.sqrt(np.mean(v_check[after] ** 2))
    assert rms_bad > 0.2 and np.abs(h_bad[after]).max() > 0.02
    assert rms_check < rms_bad


def test_feet_rolling_onto_the_toe_do_not_pull_the_position_back(kin: LegKinematics) -> None:
    """Each stance foot rolls 0.3 rad onto its toe before lift-off, as the simulated robot's
    feet do: the rolling contact point migrates from mid-foot to toe (0.075 m per step). The
    foot state moves with it, so the base position keeps up with the truth; held still it
    pulled the estimate back by most of the migration every step."""
    spec = WalkSpec(duration=2.8, heel_off=0.3)
    walk = generate_walk(spec, kin, ROBOT.q_ref)
    toe_rows = walk.right_stance & (walk.t % (2 * spec.step_duration) > 0.9 * spec.step_duration)
    assert walk.feet_position[toe_rows, 0, 2].min() > 0.015  # the generator did lift the right heel (mid-sole up)
    est = BaseStateEstimator(kin, EstimatorConfig())
    drift = []
    for i in range(len(walk.t)):
        trust = foot_trust(walk.phase[i], bool(walk.right_stance[i]), bool(walk.left_stance[i]))
        out = est.update(spec.dt, walk.quat[i], walk.gyro[i], walk.accel[i], walk.q[i], walk.qd[i], trust)
        drift.append(out.position[:2] - walk.base_position[i, :2])
    drift = np.array(drift)
    walked = np.linalg.norm(walk.base_position[-1, :2] - walk.base_position[0, :2])
    assert walked > 0.8
    # the filter starts at rest while the base moves: compare from the end of the start-up
    start = int(SETTLE / spec.dt)
    assert np.linalg.norm(drift[-1] - drift[start]) < 0.01 * walked + 0.005, drift[-1] - drift[start]
