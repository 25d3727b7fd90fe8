"""Hardware in the loop in simulation (no ROS): emulated motor controllers drive the MuJoCo robot.

The motor bridge's firmware emulator (motor_bridge.emulator.MotorEmulator) takes its shaft
state from a `ShaftSource`; `MujocoShaft` is that source for a `Simulator`:

- shaft state: joint q, dq (qpos / qvel of the leg joints) -> motor m = J q, dm = J dq
  (knee-ankle transmission) -> protocol p = direction * gear_ratio * m + zero_offset,
  v = direction * gear_ratio * dm (motor_map.MotorSpec; the firmware's SET_ZERO on top);
- torques: the firmware's PD torque per motor in protocol units t (already clamped to
  its t range, and zero in rest mode or after the 25 ms watchdog) -> motor torque
  tau_m = direction * gear_ratio * t -> joint torque tau_q = J^T tau_m, applied through
  data.qfrc_applied while the simulator's own actuators are switched off
  (Simulator.use_external_torques), for the emulator's dt.

`HilLoop` serves the emulator on the emulator side of the motor map's buses (udp_loopback:
the mirrored ports of config/motor_bridge.yaml) in a thread, stepping physics at 1 kHz
of wall time, so the real motor_bridge node drives the simulation with the protocol's
quantisation and the bus latency.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable

import can
import numpy as np

from motor_bridge.emulator import MotorEmulator
from motor_bridge.motor_map import MotorMap
from motor_bridge.runner import EmulatorLoop, PacedEmulatorLoop, Pacing
from motor_bridge.transport import open_bus
from mujoco_sim_bridge.simulator import FREE_NQ, FREE_NV, Simulator

# Buses an emulator may answer on: ones that cannot reach a real motor. On socketcan a
# simulated motor would answer the robot's bridge beside the real controllers.
EMULATED_INTERFACES = ("udp_loopback", "virtual")


def check_emulated_buses(mmap: MotorMap) -> None:
    """ValueError naming the bus when one is not an emulated (loopback or in-process) bus."""
    real = {b.name: b.interface for b in mmap.buses.values() if b.interface not in EMULATED_INTERFACES}
    if real:
        raise ValueError(f"hardware in the loop only on {EMULATED_INTERFACES} buses, not {real}: "
                         "an emulated motor must never answer on a real CAN bus")


class MujocoShaft:
    """ShaftSource on a Simulator: protocol-unit shaft state from qpos/qvel, torques to qfrc_applied.

    Constructing it switches the simulator's actuators off (use_external_torques): from
    then on only the torques given to advance() move the joints.
    """

    def __init__(self, sim: Simulator, mmap: MotorMap) -> None:
        if tuple(mmap.joint_names) != tuple(sim.robot.joint_names):
            raise ValueError(f"motor map joints {mmap.joint_names} differ from the robot's {sim.robot.joint_names}")
        self.sim = sim
        self._jac = mmap.transmission.motor_from_joint
        # direction is +/-1, so direction * gear_ratio maps both ways (see MotorSpec)
        self._scale = np.array([m.direction * m.gear_ratio for m in mmap.motors])
        self._zero = mmap.vector("zero_offset")
        # joint -> protocol in one product: the emulator reads the shafts for every frame
        self._raw_from_joint = self._scale[:, None] * self._jac
        self.joint_torques = np.zeros(len(mmap.motors))  # N m, tau_q of the last advance()
        sim.use_external_torques()

    def positions(self) -> np.ndarray:
        return self._raw_from_joint @ self.sim.data.qpos[FREE_NQ:] + self._zero

    def velocities(self) -> np.ndarray:
        return self._raw_from_joint @ self.sim.data.qvel[FREE_NV:]

    def joint_torques_for(self, torques: np.ndarray) -> np.ndarray:
        """Protocol torques per motor (N m) -> joint torques tau_q = J^T tau_m (N m)."""
        return self._jac.T @ (self._scale * np.asarray(torques, dtype=float))

    def advance(self, torques: np.ndarray, dt: float) -> None:
        """Hold the motors' torques for dt (a whole number of physics steps) and step physics."""
        physics_dt = self.sim.model.opt.timestep
        steps = round(dt / physics_dt)
        if steps < 1 or not math.isclose(steps * physics_dt, dt, rel_tol=1e-6):
            raise ValueError(f"dt {dt} s is not a whole number of physics steps of {physics_dt} s")
        self.joint_torques = self.joint_torques_for(torques)
        self.sim.apply_joint_torques(self.joint_torques)
        self.sim.step(steps)


def coupled_emulator(sim: Simulator, mmap: MotorMap, reply_length: int = 6) -> MotorEmulator:
    """The firmware emulator of every motor in mmap, its shafts being the simulated joints."""
    return MotorEmulator(mmap, MujocoShaft(sim, mmap), reply_length)


class HilLoop:
    """The coupled emulator served on the emulator side of the buses, in its own thread.

    lock guards the Simulator: hold it for anything another thread does to `sim` (services,
    pushes). after_step runs under the lock after every physics step (sensor publishing).
    """

    def __init__(self, sim: Simulator, mmap: MotorMap, after_step: Callable[[], None] | None = None,
                 reply_length: int = 6, pacing: Pacing | None = None) -> None:
        """pacing None: physics at 1 kHz of wall time (realtime); a Pacing: physics per
        command cycle, on the simulation's own clock (lockstep)."""
        check_emulated_buses(mmap)
        self.emulator = coupled_emulator(sim, mmap, reply_length)
        self.buses: dict[str, can.BusABC] = {}
        try:
            for name, spec in mmap.buses.items():
                self.buses[name] = open_bus(spec, mirrored=True)
        except (OSError, can.CanError):
            self.close()
            raise
        self.lock = threading.Lock()
        dt = float(sim.model.opt.timestep)
        self.loop: EmulatorLoop = (
            EmulatorLoop(self.emulator, self.buses, dt=dt, lock=self.lock, after_step=after_step) if pacing is None
            else PacedEmulatorLoop(self.emulator, self.buses, dt, lambda: sim.time, pacing, self.lock, after_step))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self.loop.run, args=(self._stop,), name="hil", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def close(self) -> None:
        """Stop serving (the motors then see no commands answered) and release the buses."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)
        for bus in self.buses.values():
            bus.shutdown()
        self.buses = {}
