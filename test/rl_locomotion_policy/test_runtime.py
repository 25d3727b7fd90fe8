"""The runtime state machine: transitions and every safety trip."""

from __future__ import annotations

import numpy as np
import pytest

from humanoid_common.robot import load_robot_config
from rl_locomotion_policy.observation import RobotState, StepCommand
from rl_locomotion_policy.runtime import INPUTS, Inputs, Mode, PolicyRuntime, SafetyLimits

ROBOT = load_robot_config()


class FakePolicy:
    """Records observations; returns a fixed action."""

    def __init__(self, action: float = 0.0) -> None:
        self.action = action
        self.seen: list[np.ndarray] = []

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        self.seen.append(obs)
        return np.full((obs.shape[0], 10), self.action)

    def joint_targets(self, actions: np.ndarray, robot: object) -> np.ndarray:
        return ROBOT.clamp_to_limits(ROBOT.q_ref + 0.25 * actions)


def _inputs(now: float = 1.0, height: float = 0.62, quat: tuple = (1, 0, 0, 0)) -> Inputs:
    state = RobotState(
        base_pos=np.array([[0, 0, height]]), base_quat=np.array([quat], float), base_lin_vel=np.zeros((1, 3)),
        base_ang_vel=np.zeros((1, 3)), joint_pos=ROBOT.q_ref[None].copy(), joint_vel=np.zeros((1, 10)),
        feet_pos=np.array([[[0, -0.12, 0], [0, 0.12, 0]]], float), feet_yaw=np.zeros((1, 2)),
    )
    command = StepCommand(np.array([[[0, -0.12, 0], [0.2, 0.12, 0]]], float), np.zeros((1, 2)),
                          np.array([[1.0, 0.0]]), np.array([0.3]))
    return Inputs(state, command, {name: now for name in INPUTS})


def _walking(action: float = 0.0) -> tuple[PolicyRuntime, FakePolicy]:
    policy = FakePolicy(action)
    rt = PolicyRuntime(policy, ROBOT)  # type: ignore[arg-type]
    assert rt.request("walk")[0]
    return rt, policy


def test_transitions_by_request() -> None:
    rt = PolicyRuntime(FakePolicy(), ROBOT)  # type: ignore[arg-type]
    assert rt.mode is Mode.IDLE
    assert rt.request("reset")[0] is False  # only from damping
    assert rt.request("stand")[2] == (Mode.IDLE, Mode.STANDING)
    assert rt.request("walk")[2] == (Mode.STANDING, Mode.WALKING)
    assert rt.request("damp")[2] == (Mode.WALKING, Mode.DAMPING)
    assert rt.request("walk")[0] is False  # damping stays until reset
    assert rt.request("reset")[2] == (Mode.DAMPING, Mode.IDLE)
    assert rt.request("fly") == (False, "unknown request 'fly'", None)


def test_walking_publishes_clamped_targets_and_idle_publishes_nothing() -> None:
    rt = PolicyRuntime(FakePolicy(), ROBOT)  # type: ignore[arg-type]
    assert rt.step(_inputs(), 1.0).q_des is None  # idle
    rt, _ = _walking(action=100.0)
    q = rt.step(_inputs(), 1.0).q_des
    assert q is not None and np.all(q <= ROBOT.upper) and np.any(q == ROBOT.upper)


def test_missing_input_waits_without_tripping() -> None:
    rt, _ = _walking()
    inputs = _inputs()
    del inputs.received["feet"]
    decision = rt.step(inputs, 1.0)
    assert decision.q_des is None and decision.waiting_for == ("feet",) and rt.mode is Mode.WALKING


def test_a_stale_trip_names_the_oldest_input_where_the_chain_broke() -> None:
    """A dead planner: desired_steps and gait_phase 80 ms old; a stalled estimator behind it
    made odom 60 ms old too. The trip names gait_phase, not odom, the first of INPUTS."""
    rt, _ = _walking()
    assert rt.step(_inputs(now=1.0), 1.0).q_des is not None
    inputs = _inputs(now=1.02)
    inputs.received.update(desired_steps=1.0, gait_phase=1.0 - 1e-9)
    decision = rt.step(inputs, 1.08)
    assert rt.mode is Mode.DAMPING and decision.transition[2].startswith("stale input gait_phase: 80 ms old")


@pytest.mark.parametrize(
    ("inputs", "now", "reason"),
    [
        (_inputs(now=1.0), 1.051, "stale input joint_states: 51 ms"),
        (_inputs(height=0.25), 1.0, "base height 0.25"),
        (_inputs(quat=(np.cos(0.45), np.sin(0.45), 0, 0)), 1.0, "tilt"),
    ],
)
def test_safety_trips_to_damping(inputs: Inputs, now: float, reason: str) -> None:
    rt, _ = _walking()
    assert rt.step(_inputs(now=now), now).q_des is not None  # targets flowing
    decision = rt.step(inputs, now)
    for _ in range(rt.limits.fall_confirm_ticks - 1):  # a fall must be seen on consecutive ticks
        if decision.transition is None:
            decision = rt.step(inputs, now)
    assert decision.q_des is None and rt.mode is Mode.DAMPING
    assert decision.transition[:2] == (Mode.WALKING, Mode.DAMPING) and reason in decision.transition[2]
    assert rt.step(_inputs(), 1.0).q_des is None  # stays in damping


def test_one_fallen_estimate_holds_the_last_targets_and_only_a_confirmed_fall_trips() -> None:
    """A single odom claiming a 60-degree tilt (a glitch, or a stranger's message) must not
    damp a walking robot: that tick repeats the last targets; three in a row trip."""
    rt, policy = _walking(action=0.4)
    sent = rt.step(_inputs(), 1.0).q_des
    tilted = _inputs(quat=(np.cos(0.52), np.sin(0.52), 0, 0))
    held = rt.step(tilted, 1.0)
    assert held.transition is None and rt.mode is Mode.WALKING
    np.testing.assert_array_equal(held.q_des, sent)
    assert held.held is not None and "tilt" in held.held and "1 of 3 ticks" in held.held  # the log says why
    assert len(policy.seen) == 1  # the outlier never reached the network
    assert rt.step(_inputs(), 1.0).q_des is not None  # upright again: the count starts over
    decisions = [rt.step(tilted, 1.0) for _ in range(3)]
    assert [d.transition is None for d in decisions] == [True, True, False]
    assert "tilt" in decisions[-1].transition[2] and "3 ticks in a row" in decisions[-1].transition[2]
    assert rt.mode is Mode.DAMPING


def test_stale_inputs_at_start_up_wait_instead_of_tripping() -> None:
    """Until targets flow, an input older than the limit (a node still starting) is waited
    for and named; the first fresh set sends targets, and only then does staleness trip."""
    rt, _ = _walking()
    decision = rt.step(_inputs(now=1.0), 1.2)
    assert decision.q_des is None and rt.mode is Mode.WALKING
    assert decision.waiting_for[0].startswith("joint_states (200 ms old")
    assert rt.step(_inputs(now=1.2), 1.2).q_des is not None and rt.flowing
    assert rt.step(_inputs(now=1.2), 1.3).transition[2].startswith("stale input joint_states: 100 ms")
    assert not rt.flowing  # damping; a new spell starts again from waiting


def test_the_first_targets_wait_for_confirm_ticks_fresh_ticks_in_a_row() -> None:
    rt = PolicyRuntime(FakePolicy(), ROBOT, SafetyLimits(confirm_ticks=3))  # type: ignore[arg-type]
    rt.request("walk")
    assert rt.step(_inputs(now=1.0), 1.0).waiting_for == ("fresh inputs (1 of 3)",)
    assert rt.step(_inputs(now=1.0), 1.2).q_des is None  # stale: the count starts again
    assert rt.step(_inputs(now=1.2), 1.2).waiting_for == ("fresh inputs (1 of 3)",)
    assert rt.step(_inputs(now=1.2), 1.21).waiting_for == ("fresh inputs (2 of 3)",)
    assert rt.step(_inputs(now=1.2), 1.22).q_des is not None and rt.flowing


def test_nan_observation_and_action_trip() -> None:
    rt, _ = _walking()
    bad = _inputs()
    bad.state.joint_vel[0, 3] = np.nan
    assert "observation" in rt.step(bad, 1.0).transition[2]
    rt, _ = _walking(action=np.nan)
    assert "action" in rt.step(_inputs(), 1.0).transition[2]


def test_standing_zeroes_the_velocity_command() -> None:
    policy = FakePolicy()
    rt = PolicyRuntime(policy, ROBOT)  # type: ignore[arg-type]
    rt.request("stand")
    rt.step(_inputs(), 1.0)
    from rl_locomotion_policy.observation import observation_slices

    np.testing.assert_allclose(policy.seen[-1][0, observation_slices()["velocity_command"]], [0.0, 0.0])
    rt.request("walk")
    rt.step(_inputs(), 1.0)
    np.testing.assert_allclose(policy.seen[-1][0, observation_slices()["velocity_command"]], [1.0, 0.0])
