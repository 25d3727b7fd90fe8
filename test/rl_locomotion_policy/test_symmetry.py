"""The left-right mirror: against an independently mirrored robot state, and the model's joint axes."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch
from tensordict import TensorDict

from humanoid_common.paths import config_file
from humanoid_common.robot import load_robot_config
from rl_locomotion_policy import symmetry
from rl_locomotion_policy.observation import OBSERVATION_SIZE, RobotState, StepCommand, build_observation

ROBOT = load_robot_config()
SWAP = np.r_[5:10, 0:5]  # joint order [right leg, left leg] -> [left leg, right leg]


def _random_state(rng: np.random.Generator, batch: int = 6) -> tuple[RobotState, StepCommand]:
    quat = rng.normal(size=(batch, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    state = RobotState(
        base_pos=rng.normal(size=(batch, 3)), base_quat=quat, base_lin_vel=rng.normal(size=(batch, 3)),
        base_ang_vel=rng.normal(size=(batch, 3)), joint_pos=rng.normal(size=(batch, 10)),
        joint_vel=rng.normal(size=(batch, 10)), feet_pos=rng.normal(size=(batch, 2, 3)),
        feet_yaw=rng.uniform(-3, 3, (batch, 2)),
    )
    command = StepCommand(steps_pos=rng.normal(size=(batch, 2, 3)), steps_yaw=rng.uniform(-3, 3, (batch, 2)),
                          velocity=rng.normal(size=(batch, 2)), phase=rng.uniform(0, 1, batch))
    return state, command


def _reflect(v: np.ndarray) -> np.ndarray:
    """A point or polar vector reflected in the world's xz plane."""
    return v * np.array([1.0, -1.0, 1.0])


def _mirrored(state: RobotState, command: StepCommand) -> tuple[RobotState, StepCommand]:
    """The same robot reflected in the world's xz plane, built from the state, not from the observation."""
    w, x, y, z = state.base_quat.T
    return (
        RobotState(
            base_pos=_reflect(state.base_pos), base_quat=np.stack([w, -x, y, -z], -1),  # R' = S R S
            base_lin_vel=_reflect(state.base_lin_vel), base_ang_vel=state.base_ang_vel * np.array([-1.0, 1.0, -1.0]),
            joint_pos=ROBOT.q_ref + (state.joint_pos - ROBOT.q_ref)[:, SWAP], joint_vel=state.joint_vel[:, SWAP],
            feet_pos=_reflect(state.feet_pos[:, ::-1]), feet_yaw=-state.feet_yaw[:, ::-1],
        ),
        StepCommand(steps_pos=_reflect(command.steps_pos[:, ::-1]), steps_yaw=-command.steps_yaw[:, ::-1],
                    velocity=command.velocity * np.array([1.0, -1.0]), phase=np.mod(command.phase + 0.5, 1.0)),
    )


def test_the_observation_mirror_is_the_observation_of_the_mirrored_robot() -> None:
    state, command = _random_state(np.random.default_rng(0))
    obs = torch.from_numpy(build_observation(state, command, ROBOT.q_ref))
    expected = build_observation(*_mirrored(state, command), ROBOT.q_ref)
    np.testing.assert_allclose(symmetry.mirror_observation(obs).numpy(), expected, atol=1e-5)
    # and it is an involution
    np.testing.assert_allclose(symmetry.mirror_observation(symmetry.mirror_observation(obs)).numpy(), obs.numpy())


def test_q_ref_is_its_own_mirror() -> None:
    # otherwise residual setpoints q_ref + a could not be mirrored by swapping a
    np.testing.assert_array_equal(ROBOT.q_ref, ROBOT.q_ref[SWAP])


def test_swapping_the_legs_mirrors_the_feet_in_the_model() -> None:
    """With the base at the origin, the left sole for q is the reflected right sole for the swapped q."""
    model = mujoco.MjModel.from_xml_path(str(config_file("mit_humanoid.xml")))
    data = mujoco.MjData(model)
    adr = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in ROBOT.joint_names]
    sites = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{side}_sole") for side in ("right", "left")]
    rng = np.random.default_rng(1)

    def soles(q: np.ndarray) -> np.ndarray:
        data.qpos[:] = 0.0
        data.qpos[3] = 1.0
        data.qpos[adr] = q
        mujoco.mj_kinematics(model, data)
        return data.site_xpos[sites].copy()

    for _ in range(5):
        q = rng.uniform(ROBOT.lower, ROBOT.upper)
        feet, feet_mirror = soles(q), soles(q[SWAP])
        np.testing.assert_allclose(feet_mirror, _reflect(feet[::-1]), atol=1e-9)
        assert abs(feet[0, 1] - feet[1, 1]) > 1e-3  # the check is not trivially met


def test_actions_swap_legs_and_augmentation_stacks_original_then_mirror() -> None:
    actions = torch.arange(20.0).reshape(2, 10)
    np.testing.assert_array_equal(symmetry.mirror_actions(actions).numpy(), actions.numpy()[:, SWAP])
    obs = torch.randn(2, OBSERVATION_SIZE)
    group = TensorDict({"policy": obs, "critic": obs.clone()}, batch_size=[2])
    obs_aug, act_aug = symmetry.augment_with_mirror(None, group, actions)
    assert obs_aug.batch_size[0] == 4 and act_aug.shape == (4, 10)
    torch.testing.assert_close(obs_aug["critic"][2:], symmetry.mirror_observation(obs))
    torch.testing.assert_close(act_aug[:2], actions)
    assert symmetry.augment_with_mirror(None, None, actions)[0] is None


def test_a_term_without_a_mirror_rule_is_refused() -> None:
    with pytest.raises(ValueError, match="foot_forces"):
        symmetry._term_mirror("foot_forces", 2)
