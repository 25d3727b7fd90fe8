"""The bridge's motor state machine (pure: no ROS, no I/O; time is passed in, in seconds).

States: disabled -> enabling (enter motor mode, ramp to q_ref) -> active (track
joint_targets) -> damping (Kp = 0, Kd > 0); fault latches on a silent motor or a motor
error code and damps every motor until `disable`. Each cycle returns one frame per motor;
the caller sends them and feeds the replies back with `on_reply`.

Safety rules enforced here, not in the node:
- a NaN/inf target is rejected and damps the robot; finite targets are clipped to the
  joint limits and then, per motor, so that Kp (m_des - m) - Kd dm stays inside the
  torque limit (the firmware does not clamp);
- no joint_targets for target_timeout (once they started flowing) -> damping;
- a motor without a reply for motor_timeout while commanded -> fault;
- every frame is encoded by the codec, which refuses NaN: a failed encode faults;
- motor health (`MotorHealth`): a motor reporting an error code or a temperature at
  temperature_fault, or whose encoder is frozen (position and velocity replies unchanged
  for frozen_encoder_time while it reports frozen_encoder_torque_share of its torque
  limit or more) faults while commanded; temperature_warn warns;
- traffic that is not the bridge's own: a command frame to one of its motors that it did
  not send (`foreign_commands`) or more replies from a motor than frames sent to it
  (`excess_replies`: someone else answers for it, so its readings cannot be trusted)
  faults while commanded and is reported in any state.
State changes and bad input become `Event`s that the node publishes on diagnostics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from motor_bridge import codec
from motor_bridge.codec import MotorCommand
from motor_bridge.motor_map import MotorMap


class State(Enum):
    DISABLED = "disabled"
    ENABLING = "enabling"
    ACTIVE = "active"
    DAMPING = "damping"
    FAULT = "fault"


COMMANDED = (State.ENABLING, State.ACTIVE, State.DAMPING, State.FAULT)  # motors in motor mode


@dataclass(frozen=True)
class BridgeSettings:
    """Node parameters the state machine needs (see config/motor_bridge.yaml)."""

    rate: float = 500.0  # Hz
    target_timeout: float = 0.1  # s
    motor_timeout: float = 0.1  # s
    enable_ramp_time: float = 2.0  # s
    damping_kd: float = 1.0  # N m s / rad
    shutdown_damping_time: float = 2.0  # s of damping commands sent on shutdown (motors in motor mode)
    master_id: int = 0  # CAN id of the host
    # 8-byte replies carry a temperature byte; deg C = raw - temperature_offset (vendor-specific)
    temperature_offset: float = 0.0
    temperature_warn: float = 70.0  # deg C: warn
    temperature_fault: float = 85.0  # deg C: fault while commanded
    frozen_encoder_time: float = 0.2  # s of unchanged position and velocity replies ...
    frozen_encoder_torque_share: float = 0.5  # ... under at least this share of the torque limit

    def __post_init__(self) -> None:
        for name in ("rate", "target_timeout", "motor_timeout", "enable_ramp_time", "damping_kd",
                     "shutdown_damping_time", "temperature_warn", "temperature_fault", "frozen_encoder_time",
                     "frozen_encoder_torque_share"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        if not math.isfinite(self.temperature_offset):
            raise ValueError(f"temperature_offset must be finite, got {self.temperature_offset}")
        if not self.temperature_warn < self.temperature_fault:
            raise ValueError(f"temperature_warn ({self.temperature_warn}) must be below temperature_fault "
                             f"({self.temperature_fault})")


@dataclass(frozen=True)
class Event:
    """level 'ok' | 'warn' | 'error'; key groups repeated bad input for throttling."""

    level: str
    key: str
    message: str


@dataclass
class MotorReadings:
    """Latest decoded state per motor, in motor space (rad, rad/s, N m); NaN until heard."""

    m: np.ndarray
    dm: np.ndarray
    tau: np.ndarray
    last_reply: np.ndarray  # s, -inf until heard

    @classmethod
    def empty(cls, n: int) -> MotorReadings:
        nan = np.full(n, np.nan)
        return cls(nan.copy(), nan.copy(), nan.copy(), np.full(n, -math.inf))


@dataclass
class MotorHealth:
    """Per motor: what the health checks remember between replies (Python lists: the
    checks run for every reply, 5000 a second, where numpy's per-element access costs more
    than the check)."""

    temperature: list[float]  # deg C, NaN until an 8-byte reply
    commands: int  # command cycles sent (one frame to every motor each)
    replies: list[int]  # replies from each motor
    last_pv: list[tuple[float, float] | None]  # the previous reply's (position, velocity), protocol units
    frozen_since: list[float]  # s, since when the encoder is unchanged under torque; NaN while it moves
    loaded: list[float]  # N m: the torque from which an unchanged encoder counts as frozen

    @classmethod
    def empty(cls, n: int, loaded: list[float]) -> MotorHealth:
        return cls([math.nan] * n, 0, [0] * n, [None] * n, [math.nan] * n, loaded)


@dataclass
class Counters:
    """Bad input and traffic, for diagnostics and the benchmark."""

    values: dict[str, int] = field(default_factory=lambda: dict.fromkeys(
        ("frames_sent", "replies", "malformed_frames", "unknown_ids", "foreign_frames", "foreign_commands",
         "excess_replies", "bus_errors", "tx_full", "rejected_targets", "clipped_targets", "encode_errors"), 0))

    def add(self, key: str, n: int = 1) -> None:
        self.values[key] = self.values.get(key, 0) + n


class BridgeCore:
    """State, targets and readings of all motors; see the module docstring."""

    def __init__(self, mmap: MotorMap, settings: BridgeSettings, now: float) -> None:
        self.mmap = mmap
        self.settings = settings
        self.state = State.DISABLED
        self.readings = MotorReadings.empty(len(mmap.motors))
        self.counters = Counters()
        self.events: list[Event] = []
        self._index = mmap.motor_index()
        self._command_ids = {(m.bus, m.can_id) for m in mmap.motors}
        self._robot = mmap.robot
        self._kp = mmap.vector("kp")
        self._kd = mmap.vector("kd")
        self._limit = mmap.vector("torque_limit")
        self.health = MotorHealth.empty(len(mmap.motors), [settings.frozen_encoder_torque_share * float(limit)
                                                            for limit in self._limit])
        self._inv_kp = np.divide(1.0, self._kp, out=np.zeros_like(self._kp), where=self._kp > 0.0)
        self._no_kp_pad = np.where(self._kp > 0.0, 0.0, np.inf)
        self._specials: list[bytes] = []  # special frames to send to every motor next cycle
        self._since = now  # s, entry time of the current state
        self._ramp_from = mmap.robot.q_ref.copy()
        self._target: np.ndarray | None = None
        self._last_target = -math.inf
        self._silent_disabled: tuple[str, ...] = ()

    @property
    def target(self) -> np.ndarray | None:
        """The latest accepted joint target (rad, clipped to the limits), None before any."""
        return None if self._target is None else self._target.copy()

    # --- inputs ---------------------------------------------------------------------------
    def set_targets(self, q_des: np.ndarray, now: float) -> None:
        """Joint-space q_des (rad, joint order). NaN/inf -> rejected and damping; else clipped."""
        q = np.asarray(q_des, dtype=float)
        if q.shape != (len(self.mmap.motors),) or not np.all(np.isfinite(q)):
            self.reject_targets(f"shape {q.shape}, non-finite or wrong size", now)
            return
        clipped = self._robot.clamp_to_limits(q)
        if not np.array_equal(clipped, q):
            self.counters.add("clipped_targets")
            self._emit("warn", "clip", "joint_targets outside joint limits, clipped")
        self._target, self._last_target = clipped, now

    def reject_targets(self, reason: str, now: float) -> None:
        """An invalid joint_targets message (NaN, unknown joint, ...): counted, and damping."""
        self.counters.add("rejected_targets")
        self._emit("error", "target", f"rejected joint_targets: {reason}")
        if self.state in (State.ACTIVE, State.ENABLING):
            self._enter(State.DAMPING, now, "warn", "damping: invalid joint_targets")

    def on_reply(self, bus: str, arbitration_id: int, data: bytes, now: float) -> int | None:
        """A frame received on `bus`; returns the motor index it updated, or None (counted)."""
        if arbitration_id != self.settings.master_id:
            if (bus, arbitration_id) in self._command_ids:  # a command this bridge did not send
                self.counters.add("foreign_commands")
                self._distrust(now, "foreign_command", f"{bus}: a command to motor id {arbitration_id} from "
                                                       "another sender")
            else:
                self.counters.add("foreign_frames")
            return None
        try:
            motor_id = codec.reply_motor_id(data)
        except codec.FrameError as err:
            self.counters.add("malformed_frames")
            self._emit("warn", "malformed", f"{bus}: {err}")
            return None
        i = self._index.get((bus, motor_id))
        if i is None:
            self.counters.add("unknown_ids")
            self._emit("warn", "unknown_id", f"{bus}: reply from unknown motor id {motor_id}")
            return None
        spec = self.mmap.motors[i]
        reply = codec.decode_reply(data, spec.ranges)
        self.readings.m[i] = spec.from_raw_position(reply.p)
        self.readings.dm[i] = spec.from_raw_velocity(reply.v)
        self.readings.tau[i] = spec.from_raw_torque(reply.t)
        self.readings.last_reply[i] = now
        self.counters.add("replies")
        self._check_health(i, reply, now)
        return i

    # --- motor health ---------------------------------------------------------------------
    def _check_health(self, i: int, reply: codec.MotorReply, now: float) -> None:
        """One reply's health checks (module docstring): error code, temperature, a frozen
        encoder, more replies than commands."""
        joint, health, settings = self.mmap.motors[i].joint, self.health, self.settings
        health.replies[i] += 1
        if health.replies[i] > health.commands:
            self.counters.add("excess_replies")
            self._distrust(now, "excess_replies", f"{joint}: {health.replies[i]} replies to {health.commands} "
                                                  "commands (another sender answers for it)")
        if reply.error_code:
            self._fault_if_commanded(now, f"{joint} reports error code {reply.error_code}")
        if reply.temperature_raw is not None:
            celsius = reply.temperature_raw - settings.temperature_offset
            health.temperature[i] = celsius
            if celsius >= settings.temperature_fault:
                self._fault_if_commanded(now, f"{joint} at {celsius:g} C (temperature_fault "
                                              f"{settings.temperature_fault:g})")
            elif celsius >= settings.temperature_warn:
                self._emit("warn", "temperature",
                           f"{joint} at {celsius:g} C (temperature_warn {settings.temperature_warn:g})")
        self._check_encoder(i, reply, now)

    def _check_encoder(self, i: int, reply: codec.MotorReply, now: float) -> None:
        """An encoder is frozen when its position and velocity replies stay bit for bit the
        same under torque: a held joint still jitters by a count or two, a loaded motor
        that truly stands still reads a constant position only at low torque."""
        health, pv = self.health, (reply.p, reply.v)
        unchanged, health.last_pv[i] = health.last_pv[i] == pv, pv
        if not (unchanged and abs(reply.t) >= health.loaded[i] and self.state in (State.ENABLING, State.ACTIVE)):
            health.frozen_since[i] = math.nan
            return
        if math.isnan(health.frozen_since[i]):
            health.frozen_since[i] = now
        elif now - health.frozen_since[i] >= self.settings.frozen_encoder_time:
            self._fault_if_commanded(now, f"encoder of {self.mmap.motors[i].joint} frozen: position and velocity "
                                          f"unchanged for {now - health.frozen_since[i]:.3f} s at {reply.t:.1f} N m")

    def _fault_if_commanded(self, now: float, reason: str) -> None:
        if self.state in COMMANDED and self.state is not State.FAULT:
            self._enter(State.FAULT, now, "error", f"fault: {reason}, all motors damping")

    def _distrust(self, now: float, key: str, message: str) -> None:
        """Traffic on the bus that is not the bridge's own: an error in any state, a fault
        while commanded (the readings, or the motors' commands, are no longer its own)."""
        self._emit("error", key, message)
        self._fault_if_commanded(now, message)

    def on_bus_error(self, bus: str, message: str, tx_full: bool = False) -> None:
        """A send or receive error on `bus` (counted; a motor it silences will fault)."""
        self.counters.add("tx_full" if tx_full else "bus_errors")
        self._emit("warn", "tx_full" if tx_full else "bus_error", f"{bus}: {message}")

    def damp_for_shutdown(self, now: float) -> bool:
        """Damping before the bridge stops: True if the motors are in motor mode (enabling,
        active, damping, fault) and now damp, False if they are in rest mode (nothing to do;
        entering motor mode to damp a resting robot would move nothing and risk a kick)."""
        if self.state not in COMMANDED:
            return False
        if self.state is not State.FAULT and self.state is not State.DAMPING:
            self._enter(State.DAMPING, now, "warn", "damping: shutting down")
        return True

    def request(self, what: str, now: float) -> tuple[bool, str]:
        """Service request 'enable' | 'damp' | 'disable' | 'zero' -> (success, message)."""
        handler = {"enable": self._enable, "damp": self._damp, "disable": self._disable, "zero": self._zero}.get(what)
        if handler is None:
            return False, f"unknown request {what!r}"
        return handler(now)

    # --- the cycle ------------------------------------------------------------------------
    def cycle(self, now: float) -> list[tuple[str, int, bytes]]:
        """Run the watchdogs, then return (bus, CAN id, data) for one frame per motor."""
        self._watchdogs(now)
        if self._specials:
            special = self._specials.pop(0)
            self.health.commands += 1
            return [(m.bus, m.can_id, special) for m in self.mmap.motors]
        frames = []
        for i, cmd in enumerate(self._commands(now)):
            spec = self.mmap.motors[i]
            try:
                frames.append((spec.bus, spec.can_id, codec.encode_command(cmd, spec.ranges)))
            except ValueError as err:  # NaN never reaches the bus: damp everything instead
                self.counters.add("encode_errors")
                self._enter(State.FAULT, now, "error", f"fault: cannot encode {spec.joint}: {err}")
                return self.cycle(now)
        self.health.commands += 1  # one frame per motor (the caller sends them all or counts the errors)
        return frames

    def joint_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(q rad, dq rad/s, tau N m) in joint space, or None until every motor has replied."""
        r = self.readings
        if np.isnan(r.m).any():
            return None
        tr = self.mmap.transmission
        return tr.to_joint(r.m), tr.to_joint(r.dm), tr.joint_torque(r.tau)

    def drain_events(self) -> list[Event]:
        events, self.events = self.events, []
        return events

    # --- internals ------------------------------------------------------------------------
    def _emit(self, level: str, key: str, message: str) -> None:
        self.events.append(Event(level, key, message))

    def _enter(self, state: State, now: float, level: str, message: str) -> None:
        self.state, self._since = state, now
        self._emit(level, "state", message)

    def _silent(self, now: float) -> list[str]:
        late = now - self.readings.last_reply > self.settings.motor_timeout
        return [m.joint for m, bad in zip(self.mmap.motors, late, strict=True) if bad]

    def _watchdogs(self, now: float) -> None:
        if self.state in COMMANDED and self.state is not State.FAULT:
            # Count silence from the state entry, so a freshly enabled motor gets motor_timeout.
            silent = [j for j in self._silent(now) if now - self._since > self.settings.motor_timeout]
            if silent:
                self._fault_if_commanded(now, f"no reply from {silent}")
                return
        if self.state is State.DISABLED:
            self._watch_disabled(now)
        if self.state is State.ENABLING and now - self._since >= self.settings.enable_ramp_time:
            self._enter(State.ACTIVE, now, "ok", "active: holding q_ref until joint_targets arrive")
        if (self.state is State.ACTIVE and self._target is not None
                and now - self._last_target > self.settings.target_timeout):
            self._enter(State.DAMPING, now, "warn",
                        f"damping: no joint_targets for {now - self._last_target:.3f} s")

    def _watch_disabled(self, now: float) -> None:
        """Disabled motors may be unpowered: report who is silent (on change), do not fault."""
        silent = tuple(self._silent(now))
        if silent != self._silent_disabled and now - self._since > self.settings.motor_timeout:
            if silent:
                self._emit("warn", "silent", f"disabled: no reply from {list(silent)}")
            else:
                self._emit("ok", "silent", "disabled: every motor replies")
            self._silent_disabled = silent

    def _joint_command(self, now: float) -> np.ndarray:
        """Joint-space position command for ENABLING / ACTIVE (rad)."""
        q_ref = self._robot.q_ref
        if self.state is State.ENABLING:
            x = min(1.0, (now - self._since) / self.settings.enable_ramp_time)
            s = 0.5 - 0.5 * math.cos(math.pi * x)  # smooth ramp: zero velocity at both ends
            return self._ramp_from + s * (q_ref - self._ramp_from)
        return q_ref if self._target is None else self._target

    def _commands(self, now: float) -> list[MotorCommand]:
        """Motor-space PD commands converted to protocol units, one per motor."""
        n = len(self.mmap.motors)
        if self.state in (State.ENABLING, State.ACTIVE):
            m_des = self._torque_safe(self.mmap.transmission.to_motor(self._joint_command(now)))
            kp, kd = self._kp, self._kd
        else:  # disabled: zero gains (only to read the motors); damping/fault: Kp = 0, Kd > 0
            m_des = np.where(np.isnan(self.readings.m), 0.0, self.readings.m)
            kp = np.zeros(n)
            kd = np.full(n, self.settings.damping_kd) if self.state in COMMANDED else np.zeros(n)
        out = []
        for i, spec in enumerate(self.mmap.motors):
            out.append(MotorCommand(
                p=spec.to_raw_position(float(m_des[i])), v=0.0,
                kp=spec.to_raw_gain(float(kp[i])), kd=spec.to_raw_gain(float(kd[i])), t_ff=0.0,
            ))
        return out

    def _torque_safe(self, m_des: np.ndarray) -> np.ndarray:
        """Clip m_des so |Kp (m_des - m) - Kd dm| <= torque limit for the latest readings."""
        m, dm = self.readings.m, self.readings.dm
        if np.isnan(m).any():
            return m_des
        # bound = m + (+/-limit + Kd dm) / Kp; a motor with Kp = 0 has no PD torque: pad is -/+inf.
        lo = m + (self._kd * dm - self._limit) * self._inv_kp - self._no_kp_pad
        hi = m + (self._kd * dm + self._limit) * self._inv_kp + self._no_kp_pad
        return np.minimum(np.maximum(m_des, lo), hi)  # np.clip is slower on 10 elements

    def _enable(self, now: float) -> tuple[bool, str]:
        if self.state not in (State.DISABLED, State.DAMPING):
            return False, f"cannot enable from {self.state.value} (disable first after a fault)"
        silent = self._silent(now)
        if silent:
            return False, f"cannot enable: no recent reply from {silent}"
        q_now = self.joint_state()
        assert q_now is not None  # every motor replied recently
        self._ramp_from = self._robot.clamp_to_limits(q_now[0])
        self._target, self._last_target = None, -math.inf
        self._specials = [codec.ENTER_MOTOR_MODE]
        self._enter(State.ENABLING, now, "ok", f"enabling: ramp to q_ref over {self.settings.enable_ramp_time} s")
        return True, "enabling"

    def _damp(self, now: float) -> tuple[bool, str]:
        if self.state is State.FAULT:
            return True, "fault: already damping"
        if self.state is State.DISABLED:
            self._specials = [codec.ENTER_MOTOR_MODE]
        if self.state is not State.DAMPING:
            self._enter(State.DAMPING, now, "warn", "damping: requested")
        return True, "damping"

    def _disable(self, now: float) -> tuple[bool, str]:
        self._specials = [codec.EXIT_MOTOR_MODE]
        if self.state is not State.DISABLED:
            self._enter(State.DISABLED, now, "ok", f"disabled (from {self.state.value}): motors in rest mode")
        return True, "disabled"

    def _zero(self, now: float) -> tuple[bool, str]:
        if self.state is not State.DISABLED:
            return False, f"zero only when disabled (now {self.state.value})"
        self._specials = [codec.SET_ZERO]
        self._emit("warn", "state", "zero: current motor positions set as zero")
        return True, "zeroed"
