"""Bridge state machine against the emulator, in simulated time (no threads, no sleeping)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from humanoid_common.robot import load_robot_config
from motor_bridge import codec
from motor_bridge.emulator import MotorEmulator
from motor_bridge.motor_map import load_motor_map
from motor_bridge.runner import BridgeLoop, EmulatorLoop
from motor_bridge.state_machine import BridgeCore, BridgeSettings, State
from motor_bridge.transport import open_bus

ROBOT = load_robot_config()
MAP = load_motor_map(robot=ROBOT)
SETTINGS = BridgeSettings(rate=500.0, enable_ramp_time=0.2, motor_timeout=0.05, target_timeout=0.1)
DT = 1.0 / SETTINGS.rate


class Rig:
    """Core and emulator exchanging frames directly; `silent` motors' replies are dropped."""

    def __init__(self) -> None:
        self.t = 0.0
        self.core = BridgeCore(MAP, SETTINGS, self.t)
        self.emu = MotorEmulator.with_rotors(MAP, q0=ROBOT.q_ref * 0.5)
        self.silent: set[int] = set()
        self.rewrite: dict[int, Callable[[bytes], bytes]] = {}  # motor index -> what its reply becomes
        self.frames: list[tuple[str, int, bytes]] = []

    def run(self, seconds: float, target: np.ndarray | None = None) -> None:
        for _ in range(round(seconds / DT)):
            if target is not None:
                self.core.set_targets(target, self.t)
            self.frames = self.core.cycle(self.t)
            index = MAP.motor_index()
            for bus, can_id, data in self.frames:
                reply = self.emu.on_frame(bus, can_id, data, self.t)
                i = index[(bus, can_id)]
                if reply is not None and i not in self.silent:
                    self.core.on_reply(bus, 0, self.rewrite.get(i, bytes)(reply), self.t + 2e-4)
            for _ in range(2):  # shafts at 1 kHz
                self.emu.step(self.t, DT / 2)
                self.t += DT / 2

    def commands(self) -> list[codec.MotorCommand]:
        return [codec.decode_command(d, MAP.motors[i].ranges) for i, (_, _, d) in enumerate(self.frames)]

    def active(self) -> None:
        self.run(0.02)
        assert self.core.request("enable", self.t) == (True, "enabling")
        self.run(SETTINGS.enable_ramp_time + 0.05)
        assert self.core.state is State.ACTIVE


def damping(cmds: list[codec.MotorCommand]) -> bool:
    return all(c.kp == 0.0 and c.kd == pytest.approx(SETTINGS.damping_kd, abs=2e-3) for c in cmds)


def test_disabled_reads_the_motors_with_zero_gains() -> None:
    rig = Rig()
    rig.run(0.02)
    assert rig.core.state is State.DISABLED
    q, _, _ = rig.core.joint_state()
    np.testing.assert_allclose(q, ROBOT.q_ref * 0.5, atol=2e-3)  # through J^-1, direction, quantisation
    assert all(c.kp == 0.0 and c.kd == 0.0 for c in rig.commands())


def test_enable_enters_motor_mode_and_ramps_to_q_ref() -> None:
    rig = Rig()
    rig.run(0.02)
    rig.core.request("enable", rig.t)
    first = rig.core.cycle(rig.t)
    assert all(data == codec.ENTER_MOTOR_MODE for _, _, data in first) and len(first) == 10
    for bus, can_id, data in first:
        rig.emu.on_frame(bus, can_id, data, rig.t)
    rig.run(SETTINGS.enable_ramp_time + 0.05)
    assert rig.core.state is State.ACTIVE
    rig.run(1.0)  # hold q_ref: no targets yet, so no target watchdog
    assert rig.core.state is State.ACTIVE
    q, _, _ = rig.core.joint_state()
    np.testing.assert_allclose(q, ROBOT.q_ref, atol=0.03)


def test_no_targets_for_100_ms_damps() -> None:
    rig = Rig()
    rig.active()
    rig.run(0.1, target=ROBOT.q_ref)
    rig.run(0.09)
    assert rig.core.state is State.ACTIVE
    rig.run(0.02)
    assert rig.core.state is State.DAMPING and damping(rig.commands())
    assert any("no joint_targets" in e.message for e in rig.core.drain_events())


def test_shutdown_damps_motors_in_motor_mode_and_leaves_resting_ones_alone() -> None:
    walking = Rig()
    walking.active()
    walking.run(0.05, target=ROBOT.q_ref)
    assert walking.core.damp_for_shutdown(walking.t)
    walking.run(0.05)  # no more targets: the commands stay damping (Kp = 0, Kd = damping_kd)
    assert walking.core.state is State.DAMPING and damping(walking.commands())
    assert any(e.message == "damping: shutting down" for e in walking.core.drain_events())
    resting = Rig()
    resting.run(0.02)
    assert not resting.core.damp_for_shutdown(resting.t)
    resting.run(0.02)
    assert resting.core.state is State.DISABLED
    assert all(c.kp == 0.0 and c.kd == 0.0 for c in resting.commands())  # still rest mode: no motor mode entered


def test_nan_target_is_rejected_damps_and_never_reaches_the_bus() -> None:
    rig = Rig()
    rig.active()
    bad = ROBOT.q_ref.copy()
    bad[3] = math.nan
    rig.run(0.01, target=bad)
    assert rig.core.state is State.DAMPING and damping(rig.commands())
    assert rig.core.counters.values["rejected_targets"] >= 1
    assert all(all(math.isfinite(x) for x in vars(c).values()) for c in rig.commands())


def test_targets_clipped_to_limits_and_pd_torque_kept_inside_the_torque_limit() -> None:
    rig = Rig()
    rig.active()
    far = ROBOT.upper + 5.0
    rig.core.set_targets(far, rig.t)
    np.testing.assert_array_equal(rig.core.target, ROBOT.upper)
    assert rig.core.counters.values["clipped_targets"] == 1
    frames = rig.core.cycle(rig.t)
    m, dm = rig.core.readings.m, rig.core.readings.dm
    for i, (_, _, data) in enumerate(frames):
        spec = MAP.motors[i]
        cmd = codec.decode_command(data, spec.ranges)
        tau = spec.kp * (spec.from_raw_position(cmd.p) - m[i]) - spec.kd * dm[i]
        assert abs(tau) <= spec.torque_limit + spec.kp * spec.ranges.p.step(16) + 1e-6, spec.joint


def test_silent_motor_faults_and_damps_every_motor() -> None:
    rig = Rig()
    rig.active()
    rig.silent = {4}
    rig.run(0.04, target=ROBOT.q_ref)
    assert rig.core.state is State.ACTIVE
    rig.run(0.03, target=ROBOT.q_ref)
    assert rig.core.state is State.FAULT and damping(rig.commands())
    events = rig.core.drain_events()
    assert any(e.level == "error" and "right_ankle" in e.message for e in events)
    assert rig.core.request("enable", rig.t)[0] is False  # latched until disable
    rig.silent = set()
    assert rig.core.request("disable", rig.t) == (True, "disabled")
    assert all(d == codec.EXIT_MOTOR_MODE for _, _, d in rig.core.cycle(rig.t))


def test_enable_refused_while_a_motor_is_silent_and_zero_only_when_disabled() -> None:
    rig = Rig()
    assert rig.core.request("enable", rig.t)[0] is False  # never heard from the motors
    rig.silent = {0}
    rig.run(0.1)
    assert rig.core.state is State.DISABLED  # silent while disabled: reported, no fault
    assert any("no reply from ['right_hip_yaw']" in e.message for e in rig.core.drain_events())
    assert rig.core.request("enable", rig.t)[0] is False
    rig.silent = set()
    rig.run(0.02)
    assert rig.core.request("zero", rig.t) == (True, "zeroed")
    assert all(d == codec.SET_ZERO for _, _, d in rig.core.cycle(rig.t))
    rig.active()
    assert rig.core.request("zero", rig.t)[0] is False
    assert rig.core.request("damp", rig.t) == (True, "damping")
    assert rig.core.request("bogus", rig.t)[0] is False


def test_bad_frames_are_counted_never_raised() -> None:
    core = BridgeCore(MAP, SETTINGS, 0.0)
    assert core.on_reply("can0", 0, b"\x01\x02", 0.0) is None  # short
    assert core.on_reply("can0", 0, bytes.fromhex("0F7FFF7FF7FF"), 0.0) is None  # unknown id 15
    assert core.on_reply("can0", 7, bytes.fromhex("017FFF7FF7FF"), 0.0) is None  # not to the host
    assert core.on_reply("can0", 0, bytes.fromhex("017FFF7FF7FF"), 0.0) == 0
    core.on_bus_error("can1", "transmit buffer full", tx_full=True)
    core.on_bus_error("can1", "error frame")
    c = core.counters.values
    assert (c["malformed_frames"], c["unknown_ids"], c["foreign_frames"], c["replies"]) == (1, 1, 1, 1)
    assert (c["tx_full"], c["bus_errors"]) == (1, 1)
    assert {e.key for e in core.drain_events()} >= {"malformed", "unknown_id", "tx_full", "bus_error"}


def test_a_hot_motor_warns_then_faults_every_motor() -> None:
    rig = Rig()
    rig.active()
    hot = 2  # right_hip_pitch
    rig.rewrite[hot] = lambda reply: reply[:6] + bytes((75, 0))  # an 8-byte reply: 75 C, no error
    rig.run(0.05, target=ROBOT.q_ref)
    assert rig.core.state is State.ACTIVE and rig.core.health.temperature[hot] == 75.0
    assert any(e.key == "temperature" and "right_hip_pitch at 75 C" in e.message for e in rig.core.drain_events())
    rig.rewrite[hot] = lambda reply: reply[:6] + bytes((int(SETTINGS.temperature_fault) + 1, 0))
    rig.run(0.01, target=ROBOT.q_ref)
    assert rig.core.state is State.FAULT and damping(rig.commands())
    assert any("right_hip_pitch at 86 C" in e.message and e.level == "error" for e in rig.core.drain_events())


def _stuck(i: int, torque_share: float) -> Callable[[bytes], bytes]:
    """Motor i's replies with one position and velocity, at torque_share of its torque limit."""
    spec, limit = MAP.motors[i], MAP.vector("torque_limit")[i]
    frozen = codec.encode_reply(spec.can_id, 0.3, 0.0, torque_share * limit, spec.ranges)
    return lambda reply: frozen


def test_a_frozen_encoder_under_torque_faults_and_a_still_lightly_loaded_one_does_not() -> None:
    rig = Rig()
    rig.active()
    rig.rewrite[3] = _stuck(3, 0.2)  # still, at a fifth of its limit: a joint holding a pose
    rig.run(0.5, target=ROBOT.q_ref)
    assert rig.core.state is State.ACTIVE
    rig.rewrite[3] = _stuck(3, 0.7)
    rig.run(0.15, target=ROBOT.q_ref)
    assert rig.core.state is State.ACTIVE  # not yet frozen_encoder_time
    rig.run(0.1, target=ROBOT.q_ref)
    assert rig.core.state is State.FAULT and damping(rig.commands())
    assert any(f"encoder of {MAP.motors[3].joint} frozen" in e.message for e in rig.core.drain_events())


def test_commands_and_replies_from_another_sender_are_reported_and_fault_while_commanded() -> None:
    spec = MAP.motors[0]
    reply = codec.encode_reply(spec.can_id, 0.0, 0.0, 0.0, spec.ranges)
    rig = Rig()
    rig.run(0.02)
    rig.core.on_reply(spec.bus, spec.can_id, bytes(8), rig.t)  # a command to motor 0 nobody here sent
    rig.core.on_reply(spec.bus, 0, reply, rig.t)  # a second reply to one command
    assert rig.core.state is State.DISABLED  # at rest: reported, nothing to damp
    events = rig.core.drain_events()
    assert {e.key for e in events if e.level == "error"} >= {"foreign_command", "excess_replies"}
    c = rig.core.counters.values
    assert (c["foreign_commands"], c["excess_replies"], c["foreign_frames"]) == (1, 1, 0)
    for forged in ((spec.bus, spec.can_id, bytes(8)), (spec.bus, 0, reply)):
        rig = Rig()
        rig.active()
        rig.core.on_reply(*forged, rig.t)
        assert rig.core.state is State.FAULT
        rig.run(0.01)
        assert damping(rig.commands())


def test_settings_are_validated() -> None:
    with pytest.raises(ValueError, match="rate"):
        BridgeSettings(rate=0.0)
    with pytest.raises(ValueError, match="temperature_warn"):
        BridgeSettings(temperature_warn=90.0, temperature_fault=80.0)
    with pytest.raises(ValueError, match="frozen_encoder_torque_share"):
        BridgeSettings(frozen_encoder_torque_share=math.nan)


def test_loop_on_the_virtual_bus_gets_every_reply(virtual_map) -> None:
    mmap = virtual_map(MAP)
    core = BridgeCore(mmap, SETTINGS, 0.0)
    host = {n: open_bus(b) for n, b in mmap.buses.items()}
    served = {n: open_bus(b, mirrored=True) for n, b in mmap.buses.items()}
    loop, emu = BridgeLoop(core, host), EmulatorLoop(MotorEmulator.with_rotors(mmap), served)
    try:
        for _ in range(5):
            loop.send_cycle()
            assert emu.serve_once() == 10
            assert loop.receive_until(loop.clock() + 0.05)
        assert core.joint_state() is not None and len(loop.stats.latencies) == 50
        first = loop.stats.window()  # the 5 cycles' replies were timed, not counted as cycles
        assert (first.cycles, first.complete, len(first.latencies)) == (0, 0, 50)
        assert first.sent == (5,) * 10 and first.missed == (0,) * 10 and first.loss() == [0.0] * 10
        assert math.isnan(first.complete_share)
        loop.send_cycle()
        emu.serve_once()
        assert loop.receive_until(loop.clock() + 0.05)
        loop.stats.cycles, loop.stats.complete = loop.stats.cycles + 4, loop.stats.complete + 3  # as run() counts
        second = loop.stats.window()
        assert (second.cycles, second.complete, len(second.latencies)) == (4, 3, 10)
        assert second.complete_share == 0.75
        assert second.latencies == list(loop.stats.latencies)[-10:]
        loop.send_cycle()  # nobody answers this one: every motor misses its reply
        assert not loop.receive_until(loop.clock())
        emu.serve_once()  # (answered too late: drained by the next cycle, not counted as in time)
        third = loop.stats.window()
        assert third.sent == (1,) * 10 and third.missed == (1,) * 10 and third.loss() == [1.0] * 10
    finally:
        for bus in [*host.values(), *served.values()]:
            bus.shutdown()
