"""The runtime policy as a pure state machine (no ROS): inputs -> joint targets, with safety.

States: idle -> standing (policy stepping in place, zero command) -> walking (cmd_vel);
any state -> damping on a safety trip (stale input, NaN in the observation or the action,
a fall seen on fall_confirm_ticks ticks in a row; the ticks before hold the last targets)
or on request; damping stays until reset (-> idle). Start-up cannot trip on age:
until the first targets of a standing or walking spell go out, inputs that are missing or
older than the limit make the runtime wait (and say for what); from then on a stale input
trips, since targets that stop are what the bridges' watchdogs damp on. The first targets
go out only after `confirm_ticks` consecutive ticks with every input fresh, so a chain
still settling (discovery, a node's first samples) holds the robot in the harness. Idle and damping publish no
targets: the bridges go to joint damping when targets stop (100 ms watchdog), and the node
also asks the bridge to damp.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from humanoid_common.geometry import FALL_MAX_TILT, FALL_MIN_BASE_HEIGHT, fall_reason
from humanoid_common.robot import RobotConfig
from rl_locomotion_policy.export import LoadedPolicy
from rl_locomotion_policy.observation import RobotState, StepCommand, build_observation


class Mode(Enum):
    IDLE = "idle"
    STANDING = "standing"
    WALKING = "walking"
    DAMPING = "damping"


# request -> {from mode: to mode}
TRANSITIONS: dict[str, dict[Mode, Mode]] = {
    "stand": {Mode.IDLE: Mode.STANDING, Mode.WALKING: Mode.STANDING},
    "walk": {Mode.STANDING: Mode.WALKING, Mode.IDLE: Mode.WALKING},
    "damp": {Mode.IDLE: Mode.DAMPING, Mode.STANDING: Mode.DAMPING, Mode.WALKING: Mode.DAMPING},
    "reset": {Mode.DAMPING: Mode.IDLE},
}

# The base's angular velocity comes from odom (the estimator's R w_body, exact up to
# rounding: humanoid_common.contract), so the policy needs no 500 Hz imu/data stream.
INPUTS = ("joint_states", "odom", "feet", "desired_steps", "gait_phase")


@dataclass(frozen=True)
class SafetyLimits:
    max_input_age: float = 0.05  # s: older inputs trip to damping
    max_tilt: float = FALL_MAX_TILT  # |projected gravity x or y| (paper termination)
    min_base_height: float = FALL_MIN_BASE_HEIGHT  # m above the ground (paper termination)
    confirm_ticks: int = 1  # consecutive ticks with fresh inputs before the first targets
    # consecutive ticks that must see a fall before the trip: one bad estimate (a glitch, a
    # stranger's odom) is held over instead of damping a walking robot; a real fall takes
    # hundreds of ms to reach the limits, 3 ticks are 30 ms of it
    fall_confirm_ticks: int = 3


@dataclass
class Inputs:
    """Latest converted inputs and when each arrived (node clock, s)."""

    state: RobotState | None = None
    command: StepCommand | None = None
    received: dict[str, float] | None = None


@dataclass
class Decision:
    q_des: np.ndarray | None  # (10,) joint targets to publish, or None
    transition: tuple[Mode, Mode, str] | None = None  # (from, to, reason) when the mode changed
    waiting_for: tuple[str, ...] = ()  # inputs never received yet
    held: str | None = None  # why the last targets were held instead of acting on this tick's state


class PolicyRuntime:
    def __init__(self, policy: LoadedPolicy, robot: RobotConfig, limits: SafetyLimits | None = None) -> None:
        self.policy = policy
        self.robot = robot
        self.limits = limits or SafetyLimits()
        self.mode = Mode.IDLE
        self.flowing = False  # targets have gone out since the robot last stood or walked
        self._fresh_ticks = 0  # consecutive ticks with every input fresh, before flowing
        self._fall_ticks = 0  # consecutive ticks whose state says fallen
        self._last_q: np.ndarray | None = None  # the targets last sent, held over an unconfirmed fall

    def request(self, name: str) -> tuple[bool, str, tuple[Mode, Mode] | None]:
        """Apply a service request; (accepted, message, (from, to) or None)."""
        table = TRANSITIONS.get(name)
        if table is None:
            return False, f"unknown request {name!r}", None
        if self.mode not in table:
            return False, f"cannot {name} from {self.mode.value}", None
        old, self.mode = self.mode, table[self.mode]
        if self.mode not in (Mode.STANDING, Mode.WALKING):
            self.flowing = False
        return True, f"{old.value} -> {self.mode.value}", (old, self.mode)

    def _trip(self, reason: str) -> Decision:
        old, self.mode, self.flowing = self.mode, Mode.DAMPING, False
        self._fall_ticks = 0
        return Decision(None, (old, Mode.DAMPING, reason))

    def step(self, inputs: Inputs, now: float) -> Decision:
        """One control tick: the targets to publish (or None) and any mode change."""
        if self.mode in (Mode.IDLE, Mode.DAMPING):
            return Decision(None)
        received = inputs.received or {}
        missing = tuple(name for name in INPUTS if name not in received)
        if missing or inputs.state is None or inputs.command is None:
            return Decision(None, waiting_for=missing or ("state",))
        stale = [(name, now - received[name]) for name in INPUTS if now - received[name] > self.limits.max_input_age]
        if not self.flowing:
            self._fresh_ticks = 0 if stale else self._fresh_ticks + 1
            if stale:
                return Decision(None, waiting_for=tuple(f"{n} ({1e3 * age:.0f} ms old)" for n, age in stale))
            if self._fresh_ticks < self.limits.confirm_ticks:
                progress = f"fresh inputs ({self._fresh_ticks} of {self.limits.confirm_ticks})"
                return Decision(None, waiting_for=(progress,))
        if stale:
            name, age = max(stale, key=lambda item: item[1])  # the oldest: where the chain broke
            limit_ms = 1e3 * self.limits.max_input_age
            ages = ", ".join(f"{n} {1e3 * (now - received[n]):.0f}" for n in INPUTS)  # which hop stalled
            return self._trip(f"stale input {name}: {1e3 * age:.0f} ms old (limit {limit_ms:.0f} ms; ages ms: {ages})")
        state, command = inputs.state, inputs.command
        height = float(state.base_pos[0, 2] - (0.0 if state.ground_height is None else state.ground_height[0]))
        fell = fall_reason(state.base_quat[0], height, self.limits.max_tilt, self.limits.min_base_height)
        self._fall_ticks = self._fall_ticks + 1 if fell else 0
        if fell and self._fall_ticks >= self.limits.fall_confirm_ticks:
            return self._trip(f"fall: {fell} ({self._fall_ticks} ticks in a row)")
        if fell:  # not confirmed yet: hold the last targets rather than act on the outlier
            return Decision(self._last_q.copy() if self._last_q is not None and self.flowing else None,
                            held=f"fall not confirmed: {fell} ({self._fall_ticks} of "
                                 f"{self.limits.fall_confirm_ticks} ticks)")
        if self.mode is Mode.STANDING:
            command = StepCommand(command.steps_pos, command.steps_yaw, np.zeros_like(command.velocity), command.phase)
        obs = build_observation(state, command, self.robot.q_ref)
        if not np.all(np.isfinite(obs)):
            return self._trip("non-finite observation")
        action = self.policy(obs)
        if not np.all(np.isfinite(action)):
            return self._trip("non-finite action")
        self.flowing = True
        self._last_q = self.policy.joint_targets(action, self.robot)[0]
        return Decision(self._last_q.copy())
