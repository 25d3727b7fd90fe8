"""Firmware emulator: modes, quantisation, one reply per command, limp after 25 ms; on python-can's virtual bus."""

from __future__ import annotations

import can
import numpy as np
import pytest

from humanoid_common.robot import load_robot_config
from motor_bridge import codec
from motor_bridge.codec import MotorCommand, MotorRanges
from motor_bridge.emulator import FirmwareMotor, MotorEmulator
from motor_bridge.motor_map import load_motor_map
from motor_bridge.runner import EmulatorLoop
from motor_bridge.transport import open_bus

R = MotorRanges()


def command(p: float, kp: float, kd: float = 0.0) -> bytes:
    return codec.encode_command(MotorCommand(p=p, v=0.0, kp=kp, kd=kd, t_ff=0.0), R)


def test_rest_mode_replies_but_produces_no_torque() -> None:
    motor = FirmwareMotor(can_id=4, ranges=R)
    reply = codec.decode_reply(motor.handle(command(1.0, 30.0), 0.0, 0.5, 0.0), R)
    assert reply.motor_id == 4 and reply.p == pytest.approx(0.5, abs=R.p.step(16))
    assert motor.torque(0.0, 0.5, 0.0) == 0.0


def test_motor_mode_runs_the_quantised_pd_law_then_goes_limp_after_25_ms() -> None:
    motor = FirmwareMotor(can_id=1, ranges=R)
    motor.handle(codec.ENTER_MOTOR_MODE, 0.0, 0.0, 0.0)
    motor.handle(command(1.0, 30.0, 1.0), 0.001, 0.2, 0.5)
    sent = codec.decode_command(command(1.0, 30.0, 1.0), R)  # what the firmware actually holds
    # v = 0 and t_ff = 0 are sent as 2047 -> -0.0159 rad/s, -0.0088 N m: quantisation shows
    expected = sent.kp * (sent.p - 0.2) + sent.kd * (sent.v - 0.5) + sent.t_ff  # ~ 30 * 0.8 - 0.5 = 23.5 N m
    assert motor.torque(0.010, 0.2, 0.5) == pytest.approx(expected)
    assert expected == pytest.approx(23.5, abs=0.2)
    # 26 ms after the last command: gains zeroed -> no torque even while moving (limp, not damped)
    assert motor.torque(0.027, 0.2, 5.0) == 0.0
    motor.handle(codec.EXIT_MOTOR_MODE, 0.03, 0.2, 0.0)
    motor.handle(command(1.0, 30.0), 0.031, 0.2, 0.0)
    assert motor.torque(0.032, 0.2, 0.0) == 0.0  # rest mode again


def test_torque_is_clamped_to_the_motor_range() -> None:
    motor = FirmwareMotor(can_id=1, ranges=R)
    motor.handle(codec.ENTER_MOTOR_MODE, 0.0, 0.0, 0.0)
    motor.handle(command(10.0, 500.0), 0.0, 0.0, 0.0)
    assert motor.torque(0.0, 0.0, 0.0) == pytest.approx(R.t.hi)


def test_set_zero_makes_the_current_position_read_zero() -> None:
    motor = FirmwareMotor(can_id=1, ranges=R, reply_length=8)
    motor.handle(codec.SET_ZERO, 0.0, 0.7, 0.0)
    reply = codec.decode_reply(motor.handle(command(0.0, 0.0), 0.0, 0.7, 0.0), R)
    assert abs(reply.p) <= R.p.step(16) and reply.error_code == 0 and reply.temperature_raw == 0


def test_exactly_one_reply_per_command_on_the_virtual_bus(virtual_map) -> None:
    mmap = virtual_map(load_motor_map(robot=load_robot_config()))
    emu = MotorEmulator.with_rotors(mmap, reply_length=7)
    host = {n: open_bus(b) for n, b in mmap.buses.items()}
    served = {n: open_bus(b, mirrored=True) for n, b in mmap.buses.items()}
    loop = EmulatorLoop(emu, served)
    try:
        for spec in mmap.motors:
            host[spec.bus].send(can.Message(arbitration_id=spec.can_id, is_extended_id=False, data=command(0.0, 0.0)))
        host["can0"].send(can.Message(arbitration_id=0x55, is_extended_id=False, data=command(0.0, 0.0)))  # nobody
        assert loop.serve_once() == 11
        replies = []
        for name, bus in host.items():
            while (msg := bus.recv(timeout=0.0)) is not None:
                assert msg.arbitration_id == 0 and len(msg.data) == 7
                replies.append((name, msg.data[0]))
        assert sorted(replies) == sorted((m.bus, m.can_id) for m in mmap.motors)
    finally:
        for bus in [*host.values(), *served.values()]:
            bus.shutdown()


def test_rotor_dynamics_settle_at_the_commanded_position() -> None:
    mmap = load_motor_map(robot=load_robot_config())
    emu = MotorEmulator.with_rotors(mmap)
    spec = mmap.motors[0]
    emu.on_frame(spec.bus, spec.can_id, codec.ENTER_MOTOR_MODE, 0.0)
    t = 0.0
    for _ in range(1500):  # 1.5 s at 1 kHz, commanding every 2 ms like the bridge
        if round(t * 1000) % 2 == 0:
            emu.on_frame(spec.bus, spec.can_id, codec.encode_command(MotorCommand(0.3, 0.0, 30.0, 1.0, 0.0),
                                                                      spec.ranges), t)
        emu.step(t, 0.001)
        t += 0.001
    assert emu.source.positions()[0] == pytest.approx(0.3, abs=2e-3)
    assert np.all(emu.source.positions()[1:] == 0.0)  # the other motors were never enabled


def _wait_for(condition, timeout: float = 2.0) -> bool:
    import time

    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.002)
    return condition()


def test_paced_loop_steps_one_bridge_period_per_complete_cycle_and_idles_forward(virtual_map) -> None:
    """Lockstep hardware in the loop: physics per command cycle (2 steps of 1 ms for a 500 Hz
    bridge), none while the gate is shut (those cycles are not banked), idle_steps after the
    idle timeout whatever the gate says; the firmware watchdog counts simulated time."""
    import threading

    from motor_bridge.runner import PacedEmulatorLoop, Pacing

    mmap = virtual_map(load_motor_map(robot=load_robot_config()))
    emu = MotorEmulator.with_rotors(mmap)
    host = {n: open_bus(b) for n, b in mmap.buses.items()}
    served = {n: open_bus(b, mirrored=True) for n, b in mmap.buses.items()}
    gate = {"open": True}
    steps = {"n": 0}
    pacing = Pacing(steps_per_cycle=2, frames_per_cycle=len(mmap.motors), may_step=lambda: gate["open"],
                    idle_timeout=0.4, idle_steps=10)
    loop = PacedEmulatorLoop(emu, served, 0.001, lambda: 0.001 * steps["n"], pacing,
                             after_step=lambda: steps.__setitem__("n", steps["n"] + 1))
    stop = threading.Event()
    thread = threading.Thread(target=loop.run, args=(stop,), daemon=True)

    def send_cycle() -> None:
        for spec in mmap.motors:
            host[spec.bus].send(can.Message(arbitration_id=spec.can_id, is_extended_id=False, data=command(0.0, 0.0)))

    def replies() -> int:
        n = 0
        for bus in host.values():
            while bus.recv(timeout=0.0) is not None:
                n += 1
        return n

    try:
        thread.start()
        answered = 0
        for k in range(3):
            send_cycle()
            assert _wait_for(lambda k=k: loop.steps == 2 * (k + 1)), loop.steps
            answered += replies()
        assert answered == 3 * len(mmap.motors) and loop.gated_cycles == 0 and loop.idle_advances == 0
        gate["open"] = False
        for _ in range(3):
            send_cycle()
            assert _wait_for(lambda: replies() > 0)  # still answered at once
        assert _wait_for(lambda: loop.gated_cycles == 3) and loop.steps == 6
        assert _wait_for(lambda: loop.steps == 16, timeout=1.5)  # idle: 10 steps after 0.4 s
        assert loop.idle_advances == 1
        assert steps["n"] == loop.steps  # after_step ran once per physics step
    finally:
        stop.set()
        thread.join(timeout=1.0)
        for bus in [*host.values(), *served.values()]:
            bus.shutdown()


def test_the_emulator_loop_blocks_every_pass_even_when_far_behind(virtual_map, monkeypatch) -> None:
    """30 ms behind the wall clock (a busy machine), the loop steps one dt per pass and waits
    at least EMULATOR_MIN_WAIT each time: under SCHED_FIFO a loop that caught up without
    blocking held its core from every other thread of the graph."""
    import threading

    from motor_bridge import runner

    mmap = virtual_map(load_motor_map(robot=load_robot_config()))
    served = {n: open_bus(b, mirrored=True) for n, b in mmap.buses.items()}
    clock = [100.0]
    loop = EmulatorLoop(MotorEmulator.with_rotors(mmap), served, clock=lambda: clock[0])
    stop = threading.Event()
    waits: list[float] = []

    def wait(_buses: object, timeout: float) -> None:
        waits.append(timeout)
        clock[0] += timeout + (0.030 if len(waits) == 1 else 0.0)  # the first wait: a 30 ms stall
        if len(waits) == 200:
            stop.set()

    monkeypatch.setattr(runner, "wait_readable", wait)
    try:
        loop.run(stop)
    finally:
        for bus in served.values():
            bus.shutdown()
    assert min(waits) >= runner.EMULATOR_MIN_WAIT
    assert loop.steps <= len(waits) + 1  # one step per pass at most
