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


def _robot_yaml(tmp_path, edit) -> object:  # type: ignore[no-untyped-def]
    """config/robot.yaml with `edit` applied to its parsed content, the model path absolute."""
    import yaml

    from humanoid_common.paths import config_file

    raw = yaml.safe_load(config_file("robot.yaml").read_text())
    raw["model"] = str(ROBOT.model_path)
    edit(raw)
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def test_a_joint_table_that_does_not_match_the_model_is_refused_at_load(tmp_path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match=r"9 joints.*missing \['left_ankle'\]"):
        load_robot_config(_robot_yaml(tmp_path, lambda raw: raw["joints"].pop()))
    def rename(raw: dict) -> None:
        raw["joints"][0][0] = "right_hip_yew"
    with pytest.raises(ValueError, match=r"missing \['right_hip_yaw'\], unknown \['right_hip_yew'\]"):
        load_robot_config(_robot_yaml(tmp_path, rename))
    def nan_limit(raw: dict) -> None:
        raw["joints"][3][2] = float("nan")
    with pytest.raises(ValueError, match="NaN or infinite"):
        load_robot_config(_robot_yaml(tmp_path, nan_limit))
    with pytest.raises(ValueError, match="step_duration must be finite and > 0"):
        load_robot_config(_robot_yaml(tmp_path, lambda raw: raw.update(step_duration=-0.35)))
    assert load_robot_config(_robot_yaml(tmp_path, lambda raw: None)).joint_names == ROBOT.joint_names


def test_the_model_s_actuators_are_robot_yaml_s_motor_pd_and_a_drifted_gain_is_named(
        model: mujoco.MjModel) -> None:
    """Kp = 30, Kd = 1 per motor, torque within the effort column (robot.yaml): the MJCF
    repeats them, so building a model checks them; a changed copy is refused naming both."""
    from dataclasses import replace

    from humanoid_common.robot import check_model_actuators

    robot = load_robot_config()
    check_model_actuators(model, robot, "mit_humanoid.xml")  # the committed model agrees
    with pytest.raises(ValueError, match=r"right_hip_yaw_motor kp 30 differs from robot.yaml's 40"):
        check_model_actuators(model, replace(robot, kp=40.0), "mit_humanoid.xml")
    with pytest.raises(ValueError, match=r"right_hip_yaw_motor kd \(kv\) 1 differs from robot.yaml's 2"):
        check_model_actuators(model, replace(robot, kd=2.0), "mit_humanoid.xml")
    effort = robot.effort_limit.copy()
    effort[3] = 150.0
    with pytest.raises(ValueError, match=r"right_knee_motor force range 144 differs from robot.yaml's 150"):
        check_model_actuators(model, replace(robot, effort_limit=effort), "mit_humanoid.xml")


def test_robot_yaml_s_com_offset_is_the_model_s_and_a_drifted_one_is_named(model: mujoco.MjModel) -> None:
    from dataclasses import replace

    from humanoid_common.robot import check_model_com

    robot = load_robot_config()
    check_model_com(model, robot, "mit_humanoid.xml")
    with pytest.raises(ValueError, match=r"CoM offset at q_ref \[0\.0136, 0\.0016, -0\.030\d\] m differs from "
                                         r"robot.yaml's com_offset \[0\.0, 0\.0, 0\.0\]"):
        check_model_com(model, replace(robot, com_offset=np.zeros(3)), "mit_humanoid.xml")


def test_the_model_s_knee_ankle_transmission_is_robot_yaml_s(model: mujoco.MjModel) -> None:
    """The ankle motor drives knee + ankle (the MJCF's fixed tendon, J[ankle, knee] = 1);
    the check refuses a model whose tendon is another (here: the knee left out)."""
    from humanoid_common.robot import check_model_actuators, model_motor_from_joint

    robot = load_robot_config()
    jac = model_motor_from_joint(model, robot.joint_names)
    knee, ankle = robot.joint_names.index("right_knee"), robot.joint_names.index("right_ankle")
    assert jac[ankle, knee] == 1.0 and jac[ankle, ankle] == 1.0 and jac[knee].tolist() == np.eye(10)[knee].tolist()
    np.testing.assert_array_equal(jac, robot.motor_from_joint)
    drifted = mujoco.MjModel.from_xml_path(str(robot.model_path))
    tendon = drifted.tendon("right_ankle_motor").id
    start = int(drifted.tendon_adr[tendon])
    knee_wrap = next(w for w in range(start, start + int(drifted.tendon_num[tendon]))
                     if drifted.wrap_objid[w] == drifted.joint("right_knee").id)
    drifted.wrap_prm[knee_wrap] = 0.0
    with pytest.raises(ValueError, match=r"transmission differs from robot.yaml's motor_space_pd for the motors of "
                                         r"\['right_ankle'\]"):
        check_model_actuators(drifted, robot, "drifted.xml")
