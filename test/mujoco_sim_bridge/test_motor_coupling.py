"""Hardware in the loop, pure core: emulated motor controllers coupled to the MuJoCo robot.

Hand-computed torques through the motor map and the transmission, the harnessed robot held
at q_ref through the bridge core and the emulator on python-can's virtual bus (same pose
as the simulator's own PD within quantisation), and the firmware's limp-after-25 ms.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from humanoid_common.robot import load_robot_config
from motor_bridge import codec
from motor_bridge.codec import MotorCommand
from motor_bridge.emulator import FIRMWARE_TIMEOUT, MotorEmulator
from motor_bridge.motor_map import BusSpec, MotorMap, joint_to_raw_positions, load_motor_map
from motor_bridge.runner import BridgeLoop, EmulatorLoop
from motor_bridge.state_machine import BridgeCore, BridgeSettings, State
from motor_bridge.transport import open_bus
from mujoco_sim_bridge.config import node_config_from_params
from mujoco_sim_bridge.motor_coupling import MujocoShaft, check_emulated_buses, coupled_emulator
from mujoco_sim_bridge.simulator import SimState, Simulator

ROBOT = load_robot_config()
Q_REF = ROBOT.q_ref
MMAP = load_motor_map(robot=ROBOT)
_CHANNELS = itertools.count()
R_KNEE, R_ANKLE, L_KNEE, L_ANKLE = (ROBOT.joint_names.index(j) for j in
                                    ("right_knee", "right_ankle", "left_knee", "left_ankle"))


def _set_joints(sim: Simulator, q: np.ndarray, dq: np.ndarray | None = None) -> None:
    sim.data.qpos[7:] = q
    sim.data.qvel[6:] = np.zeros(10) if dq is None else dq
    sim.forward()


def _hold(emu: MotorEmulator, q_des: np.ndarray, now: float, kp: float = 30.0, kd: float = 0.0) -> list[MotorCommand]:
    """Every motor: PD command to joint pose q_des (protocol units); returns what the firmware holds."""
    held = []
    for spec, p in zip(MMAP.motors, joint_to_raw_positions(MMAP, q_des), strict=True):
        frame = codec.encode_command(MotorCommand(float(p), 0.0, spec.to_raw_gain(kp), spec.to_raw_gain(kd), 0.0),
                                     spec.ranges)
        emu.on_frame(spec.bus, spec.can_id, frame, now)
        held.append(codec.decode_command(frame, spec.ranges))
    return held


def _enter_motor_mode(emu: MotorEmulator, now: float) -> None:
    for spec in MMAP.motors:
        emu.on_frame(spec.bus, spec.can_id, codec.ENTER_MOTOR_MODE, now)


def test_shaft_state_goes_through_direction_gear_ratio_zero_offset_and_transmission() -> None:
    # a made-up map for the right ankle: reversed, geared 2:1, zero at 0.3 rad
    odd = list(MMAP.motors)
    odd[R_ANKLE] = dataclasses.replace(odd[R_ANKLE], direction=-1.0, gear_ratio=2.0, zero_offset=0.3)
    mmap = MotorMap(tuple(odd), MMAP.buses, MMAP.transmission, ROBOT)
    sim = Simulator(ROBOT)
    shaft = MujocoShaft(sim, mmap)
    q, dq = Q_REF.copy(), np.zeros(10)
    q[R_KNEE], q[R_ANKLE], dq[R_KNEE], dq[R_ANKLE] = 1.0, -0.4, 0.5, 0.25
    q[L_KNEE], dq[L_KNEE] = 0.8, -1.0
    _set_joints(sim, q, dq)
    p, v = shaft.positions(), shaft.velocities()
    # right ankle motor m = knee + ankle = 0.6 -> p = -2 * 0.6 + 0.3; dm = 0.75 -> v = -1.5
    assert p[R_ANKLE] == pytest.approx(-0.9) and v[R_ANKLE] == pytest.approx(-1.5)
    assert p[R_KNEE] == pytest.approx(1.0) and v[R_KNEE] == pytest.approx(0.5)
    # the left leg's motors are mounted reversed in the real map (direction -1)
    assert p[L_KNEE] == pytest.approx(-0.8) and v[L_KNEE] == pytest.approx(1.0)
    # torques back: protocol t on the right ankle -> tau_m = -2 t -> joint: knee and ankle get tau_m
    t = np.zeros(10)
    t[R_ANKLE] = 5.0
    tau_q = shaft.joint_torques_for(t)
    assert tau_q[R_KNEE] == pytest.approx(-10.0) and tau_q[R_ANKLE] == pytest.approx(-10.0)
    assert np.count_nonzero(tau_q) == 2


def test_joint_offset_gives_jt_kp_j_dq_within_quantisation_and_the_own_pd_is_off() -> None:
    sim = Simulator(ROBOT)
    emu = coupled_emulator(sim, MMAP)
    dq = np.zeros(10)
    dq[[2, R_KNEE, R_ANKLE, L_KNEE, L_ANKLE]] = [0.2, 0.1, -0.05, -0.1, 0.15]
    _set_joints(sim, Q_REF + dq)
    _enter_motor_mode(emu, 0.0)
    held = _hold(emu, Q_REF, 0.0)
    tau_q = emu.source.joint_torques_for(emu.torques(0.001))
    # hand-computed: motor errors J (q_ref - q) = -J dq, tau_q = J^T 30 (-J dq)
    # right hip pitch -6.0; right knee motor -3.0, ankle motor (knee + ankle) -1.5 ->
    # knee -4.5, ankle -1.5; left knee motor +3.0, ankle motor -1.5 -> knee 1.5, ankle -1.5
    expected = np.zeros(10)
    expected[[2, R_KNEE, R_ANKLE, L_KNEE, L_ANKLE]] = [-6.0, -4.5, -1.5, 1.5, -1.5]
    jac = ROBOT.motor_from_joint
    np.testing.assert_allclose(expected, -30.0 * jac.T @ jac @ dq, atol=1e-12)
    # quantisation: kp 12 bits over 0..500 (30 -> 29.9145...), p 16 bits, v = t_ff = 0 on
    # the 12-bit midpoints (kd = 0 here, t_ff of the 144 N m knee up to 0.035 N m)
    assert held[0].kp == pytest.approx(30.0, abs=MMAP.motors[0].ranges.kp.step(12))  # the codec truncates
    np.testing.assert_allclose(tau_q, expected, rtol=0.004, atol=0.08)
    # the firmware's own law, exactly, from what it decoded
    theta = emu.source.positions()
    exact = np.array([c.kp * (c.p - th) + c.t_ff for c, th in zip(held, theta, strict=True)])
    np.testing.assert_allclose(emu.torques(0.001), exact, atol=1e-9)
    emu.step(0.001, 0.001)
    np.testing.assert_allclose(sim.data.qfrc_applied[6:], tau_q, atol=1e-9)
    assert np.all(sim.data.qfrc_actuator[6:] == 0.0), "the MJCF's PD must be off in the loop"


def _virtual_map() -> MotorMap:
    """The motor map with every bus on a fresh in-process python-can virtual channel."""
    tag = next(_CHANNELS)
    buses = {n: BusSpec(n, "virtual", f"hil-test-{tag}-{n}") for n in MMAP.buses}
    return MotorMap(MMAP.motors, buses, MMAP.transmission, ROBOT)


def _run_bridge_on_virtual_bus(sim: Simulator, seconds: float) -> BridgeCore:
    """BridgeCore -> virtual CAN -> coupled emulator -> MuJoCo, on a simulated clock (1 kHz physics, 500 Hz bus)."""
    mmap = _virtual_map()
    clock = [0.0]
    core = BridgeCore(mmap, BridgeSettings(enable_ramp_time=0.1), 0.0)
    host = {n: open_bus(b) for n, b in mmap.buses.items()}
    served = {n: open_bus(b, mirrored=True) for n, b in mmap.buses.items()}
    bridge = BridgeLoop(core, host, clock=lambda: clock[0])
    emu_loop = EmulatorLoop(coupled_emulator(sim, mmap), served, clock=lambda: clock[0])
    try:
        for k in range(round(seconds * 1000)):
            clock[0] = k * 1e-3
            if k % 2 == 0:
                if k == 4:  # the first cycles only read the motors; enable once all replied
                    assert core.request("enable", clock[0])[0]
                if k % 10 == 0 and core.state is State.ACTIVE:
                    core.set_targets(Q_REF, clock[0])  # 100 Hz, like the policy
                bridge.send_cycle()
                emu_loop.serve_once()
                assert bridge.receive_until(clock[0]), "a reply is missing on the virtual bus"
            emu_loop.emulator.step(clock[0], 1e-3)
    finally:
        for bus in [*host.values(), *served.values()]:
            bus.shutdown()
    return core


def test_bridge_and_coupled_emulator_hold_the_harnessed_robot_like_the_internal_pd() -> None:
    seconds = 0.6
    internal = Simulator(ROBOT)
    internal.release_on_target = False  # both stay in the harness
    for _ in range(round(seconds * 100)):
        internal.set_targets(Q_REF)
        internal.step(internal.steps_per_policy)
    hil = Simulator(ROBOT)
    core = _run_bridge_on_virtual_bus(hil, seconds)
    assert core.state is State.ACTIVE and hil.state is SimState.HELD
    q_int, q_hil = internal.joint_state().position, hil.joint_state().position
    # 16-bit positions (0.4 mrad) and the 12-bit v/t_ff midpoints (|t_ff| <= 0.035 N m
    # over Kp 30: ~1 mrad) bound the difference
    np.testing.assert_allclose(q_hil, q_int, atol=3e-3)
    # and the bridge reads back the simulated joints through the protocol
    q_bridge = core.joint_state()[0]
    np.testing.assert_allclose(q_bridge, q_hil, atol=1e-3)  # 16-bit positions, one cycle old


def test_motors_go_limp_25_ms_after_the_last_command_in_the_coupled_sim() -> None:
    sim = Simulator(ROBOT)
    emu = coupled_emulator(sim, MMAP)
    _set_joints(sim, Q_REF + 0.1)
    _enter_motor_mode(emu, 0.0)
    _hold(emu, Q_REF, 0.0, kp=30.0, kd=1.0)
    t = 0.0
    while t < FIRMWARE_TIMEOUT - 0.002:
        t += 1e-3
        emu.step(t, 1e-3)
        assert np.abs(emu.source.joint_torques).max() > 0.5, f"PD torque expected at {t:.3f} s"
    t = FIRMWARE_TIMEOUT + 0.002
    emu.step(t, 1e-3)
    assert np.all(emu.source.joint_torques == 0.0) and np.all(sim.data.qfrc_applied[6:] == 0.0)
    # limp, not damped: the harnessed legs move under gravity and nothing resists
    before = sim.joint_state().position
    for _ in range(50):
        t += 1e-3
        emu.step(t, 1e-3)
        assert np.all(sim.data.qfrc_actuator[6:] == 0.0) and np.all(sim.data.qfrc_applied[6:] == 0.0)
    assert np.abs(sim.joint_state().position - before).max() > 1e-3
    # a new command brings the PD back at once
    _hold(emu, Q_REF, t, kp=30.0, kd=1.0)
    emu.step(t + 1e-3, 1e-3)
    assert np.abs(emu.source.joint_torques).max() > 0.5


def test_simulator_watchdog_is_off_with_external_torques() -> None:
    sim = Simulator(ROBOT)
    MujocoShaft(sim, MMAP)
    sim.release()
    sim.step(150)  # 150 ms without joint_targets: the bridge's watchdog, not the simulator's
    assert sim.state is not SimState.DAMPING
    np.testing.assert_array_equal(sim.model.actuator_gainprm[:, 0], 0.0)
    np.testing.assert_array_equal(sim.model.actuator_biasprm[:, 1:3], 0.0)
    # another simulator keeps its PD (the model is per simulator, the MJCF unchanged)
    np.testing.assert_array_equal(Simulator(ROBOT).model.actuator_biasprm[:, 2], -ROBOT.kd)


def test_can_emulator_actuation_needs_realtime_or_lockstep_and_a_known_name() -> None:
    cfg = node_config_from_params({"actuation": "can_emulator"})
    assert cfg.actuation == "can_emulator" and cfg.timing_mode == "realtime"
    assert node_config_from_params({"actuation": "can_emulator", "timing_mode": "lockstep"}).timing_mode == "lockstep"
    with pytest.raises(ValueError, match="realtime or lockstep"):
        node_config_from_params({"actuation": "can_emulator", "timing_mode": "fast"})
    with pytest.raises(ValueError, match="actuation"):
        node_config_from_params({"actuation": "magic"})


def test_the_emulator_refuses_a_real_can_bus() -> None:
    real = dict(MMAP.buses)
    real["can0"] = BusSpec("can0", "socketcan", "can0")
    with pytest.raises(ValueError, match="never answer on a real CAN bus"):
        check_emulated_buses(MotorMap(MMAP.motors, real, MMAP.transmission, ROBOT))
    check_emulated_buses(MMAP)  # the repository's udp_loopback buses are fine
