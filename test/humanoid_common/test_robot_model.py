"""The MJCF pins the data sheet (shared/reference/mit_humanoid_facts.md)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from humanoid_common.robot import load_robot_config

ROBOT = load_robot_config()


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(ROBOT.model_path))


def _at_q_ref(model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("q_ref").id)
    mujoco.mj_forward(model, data)
    return data


def test_total_mass_matches_data_sheet(model: mujoco.MjModel) -> None:
    assert model.body_subtreemass[model.body("base").id] == pytest.approx(24.8885, rel=0.005)


def test_joint_order_and_limits_match_robot_config(model: mujoco.MjModel) -> None:
    hinge_names = [model.joint(i).name for i in range(model.njnt) if model.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE]
    assert tuple(hinge_names) == ROBOT.joint_names
    assert ROBOT.joint_names[:5] == ("right_hip_yaw", "right_hip_abad", "right_hip_pitch", "right_knee", "right_ankle")
    for i, name in enumerate(ROBOT.joint_names):
        np.testing.assert_allclose(model.jnt_range[model.joint(name).id], [ROBOT.lower[i], ROBOT.upper[i]])
    actuator_names = [model.actuator(i).name for i in range(model.nu)]
    assert actuator_names == [f"{n}_motor" for n in ROBOT.joint_names]
    np.testing.assert_allclose(model.actuator_forcerange[:, 1], ROBOT.effort_limit)


def test_keyframe_is_q_ref(model: mujoco.MjModel) -> None:
    np.testing.assert_allclose(model.key("q_ref").qpos[7:], ROBOT.q_ref)


def test_soles_at_q_ref_are_symmetric_below_the_base_and_apart(model: mujoco.MjModel) -> None:
    data = _at_q_ref(model)
    base = data.xpos[model.body("base").id]
    right = data.site_xpos[model.site("right_sole").id] - base
    left = data.site_xpos[model.site("left_sole").id] - base
    # mirror about the sagittal plane
    np.testing.assert_allclose(right * [1, -1, 1], left, atol=1e-6)
    assert -right[2] == pytest.approx(0.613, abs=0.005)
    assert left[1] - right[1] == pytest.approx(0.25, abs=0.01)


def test_straight_leg_length_and_com(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)  # q = 0: straight legs
    base = data.xpos[model.body("base").id]
    assert base[2] - data.site_xpos[model.site("right_sole").id][2] == pytest.approx(0.7459, abs=0.001)
    data = _at_q_ref(model)
    com = data.subtree_com[model.body("base").id] - data.xpos[model.body("base").id]
    np.testing.assert_allclose(com, [0.0136, 0.0016, -0.0303], atol=0.003)


def test_stance_keyframe_touches_ground_without_penetration(model: mujoco.MjModel) -> None:
    data = _at_q_ref(model)
    lowest = min(data.site_xpos[model.site(f"{s}_{p}").id][2] for s in ("right", "left") for p in ("toe", "heel"))
    assert 0.0 <= lowest < 0.002


def test_motor_space_pd_equals_transmission_stiffness(model: mujoco.MjModel) -> None:
    """A MuJoCo fixed tendon reproduces motor-space PD: joint stiffness = J^T Kp J."""
    data = _at_q_ref(model)
    jac = ROBOT.motor_from_joint
    data.ctrl[:] = jac @ ROBOT.q_ref
    eps = 1e-3
    measured = np.zeros((10, 10))
    for j in range(10):
        data.qpos[7:] = ROBOT.q_ref
        data.qpos[7 + j] += eps
        data.qvel[:] = 0
        mujoco.mj_forward(model, data)
        measured[:, j] = -data.qfrc_actuator[6:] / eps
    np.testing.assert_allclose(measured, ROBOT.joint_stiffness(), atol=1e-6)
    knee_ankle = measured[np.ix_([3, 4], [3, 4])]
    np.testing.assert_allclose(knee_ankle, [[60.0, 30.0], [30.0, 30.0]], atol=1e-6)
    np.testing.assert_allclose(model.dof_armature[6:], [0.01188, 0.01188, 0.0198, 0.0792, 0.04752] * 2)
