"""The CAN I/O loops (python-can, no ROS): the bridge's send/receive cycle and the emulator's server.

Both run in a thread of their node (or in the benchmark) and keep the logic in the pure
cores: `BridgeCore` (state_machine) and `MotorEmulator` (emulator).
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import can

from motor_bridge.emulator import MASTER_ID, MotorEmulator
from motor_bridge.state_machine import BridgeCore
from motor_bridge.transport import send_frames, wait_readable


@dataclass(frozen=True)
class CycleWindow:
    """The cycles since the previous window: how many, how many complete, reply latencies
    (s), and per motor the frames sent and the replies that missed their cycle."""

    cycles: int
    complete: int
    latencies: list[float]
    sent: tuple[int, ...] = ()
    missed: tuple[int, ...] = ()

    def loss(self) -> list[float]:
        """Per motor, the share of its frames without a reply in their cycle (NaN: none sent)."""
        return [m / s if s else math.nan for s, m in zip(self.sent, self.missed, strict=True)]

    @property
    def complete_share(self) -> float:
        """Share of the cycles whose every reply arrived in time (NaN without cycles)."""
        return self.complete / self.cycles if self.cycles else math.nan


@dataclass
class CycleStats:
    """Per-cycle timing: complete = every motor's reply arrived before the next cycle."""

    cycles: int = 0
    complete: int = 0
    latencies: deque[float] = field(default_factory=lambda: deque(maxlen=200_000))  # s, send -> reply
    latency_count: int = 0  # replies timed since the start (the deque keeps the newest)
    overruns: int = 0  # cycles started late by more than one period
    sent: list[int] = field(default_factory=list)  # per motor: frames sent since the last window
    missed: list[int] = field(default_factory=list)  # per motor: of those, unanswered within their cycle
    _marks: tuple[int, int, int] = (0, 0, 0)  # cycles, complete, latency_count at the last window

    def add_latency(self, seconds: float) -> None:
        self.latencies.append(seconds)
        self.latency_count += 1

    def count_replies(self, sent: set[int], unanswered: set[int], motors: int) -> None:
        """One cycle's frames: the motors sent to and those that did not answer in time."""
        if len(self.sent) != motors:
            self.sent, self.missed = [0] * motors, [0] * motors
        for i in sent:
            self.sent[i] += 1
        for i in unanswered:
            self.missed[i] += 1

    def window(self) -> CycleWindow:
        """The cycles and replies since the previous call (since the start at the first)."""
        cycles, complete, count = self._marks
        fresh = min(self.latency_count - count, len(self.latencies))
        out = CycleWindow(self.cycles - cycles, self.complete - complete,
                          list(self.latencies)[len(self.latencies) - fresh:] if fresh else [],
                          tuple(self.sent), tuple(self.missed))
        self._marks = (self.cycles, self.complete, self.latency_count)
        self.sent, self.missed = [0] * len(self.sent), [0] * len(self.missed)
        return out


class BridgeLoop:
    """Sends the core's frames every period and collects replies until the next deadline."""

    def __init__(self, core: BridgeCore, buses: dict[str, can.BusABC], lock: threading.Lock | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        missing = set(core.mmap.buses) - set(buses)
        if missing:
            raise ValueError(f"no open bus for {sorted(missing)}")
        self.core, self.buses, self.clock = core, buses, clock
        self.lock = lock or threading.Lock()
        self.stats = CycleStats()
        self._sent_at: dict[int, float] = {}

    def send_cycle(self) -> None:
        """One cycle's frames onto the buses; send errors are counted by the core, never raised."""
        with self.lock:
            now = self.clock()
            frames = self.core.cycle(now)
        index = self.core.mmap.motor_index()
        self._sent_at = {}
        per_bus: dict[str, list[can.Message]] = {}
        for bus_name, can_id, data in frames:
            per_bus.setdefault(bus_name, []).append(can.Message(arbitration_id=can_id, is_extended_id=False, data=data))
        for bus_name, msgs in per_bus.items():
            try:
                send_frames(self.buses[bus_name], msgs)
            except can.CanError as err:  # socketcan says ENOBUFS "No buffer space", ours "buffer full"
                with self.lock:
                    self.core.on_bus_error(bus_name, str(err), tx_full="buffer" in str(err).lower())
                continue
            sent_at = self.clock()
            for msg in msgs:
                self._sent_at[index[(bus_name, msg.arbitration_id)]] = sent_at
        with self.lock:
            self.core.counters.add("frames_sent", len(self._sent_at))

    def receive_until(self, deadline: float) -> bool:
        """Read replies until deadline (monotonic s) or all sent frames answered; True if all were."""
        pending = set(self._sent_at)
        buses = list(self.buses.items())
        while True:
            for name, bus in buses:
                self._drain(name, bus, pending)
            now = self.clock()
            if not pending or now >= deadline:
                self.stats.count_replies(set(self._sent_at), pending, len(self.core.mmap.motors))
                return not pending
            wait_readable([b for _, b in buses], min(deadline - now, 0.002))

    def _drain(self, name: str, bus: can.BusABC, pending: set[int]) -> None:
        while True:
            try:
                msg = bus.recv(timeout=0.0)
            except can.CanError as err:
                with self.lock:
                    self.core.on_bus_error(name, f"receive failed: {err}")
                return
            if msg is None:
                return
            now = self.clock()
            if msg.is_error_frame:
                with self.lock:
                    self.core.on_bus_error(name, "error frame")
                continue
            with self.lock:
                i = self.core.on_reply(name, msg.arbitration_id, bytes(msg.data), now)
            if i is not None and i in pending:
                pending.discard(i)
                self.stats.add_latency(now - self._sent_at[i])

    def run(self, stop: threading.Event, after_cycle: Callable[[], None] | None = None,
            cycles: int | None = None, before_cycle: Callable[[], None] | None = None) -> None:
        """Run cycles at settings.rate until stop is set (or `cycles` cycles have run);
        before_cycle runs first in each (the node hands the core its newest targets there)."""
        period = 1.0 / self.core.settings.rate
        next_start = self.clock()
        while not stop.is_set() and (cycles is None or self.stats.cycles < cycles):
            if before_cycle is not None:
                before_cycle()
            self.send_cycle()
            next_start += period
            all_in = self.receive_until(next_start)
            self.stats.cycles += 1
            self.stats.complete += int(all_in)
            if after_cycle is not None:
                after_cycle()
            lag = self.clock() - next_start
            if lag > period:  # fell behind (e.g. the machine was busy): resynchronise, count it
                self.stats.overruns += 1
                next_start = self.clock()
            elif lag < 0.0:  # every reply is in early: idle until the next cycle
                time.sleep(-lag)


@dataclass(frozen=True)
class Pacing:
    """Physics paced by the bus rather than the wall clock (hardware in the loop in lockstep).

    Every complete command cycle (a frame for each motor) advances steps_per_cycle physics
    steps, while may_step() allows it (the simulator holds time at the policy's last target
    plus one period, as the internal-PD lockstep does; it waives that once the policy has
    been silent too long). Nothing stays frozen: with no step for idle_timeout wall seconds
    (a disabled or dead bridge, a robot still held) idle_steps are taken anyway, so the
    firmware watchdog acts in simulated time as it would on the robot.
    """

    steps_per_cycle: int
    frames_per_cycle: int
    may_step: Callable[[], bool]
    idle_timeout: float  # wall s without a step before idle_steps are taken anyway
    idle_steps: int  # one policy period, as the internal-PD lockstep advances a held robot


# s the emulator thread waits per pass at least (frames arriving end the wait early): behind
# the wall clock it steps at most one dt per pass instead of replaying its backlog at once
EMULATOR_MIN_WAIT = 0.0002


class EmulatorLoop:
    """Serves emulated motors: answers each frame at once, steps the shafts at a fixed dt."""

    def __init__(self, emulator: MotorEmulator, buses: dict[str, can.BusABC], dt: float = 0.001,
                 clock: Callable[[], float] = time.monotonic, lock: threading.Lock | None = None,
                 after_step: Callable[[], None] | None = None) -> None:
        # lock: held while frames are served and the shafts step, so another thread (the
        # simulator node's services) can touch a shared ShaftSource; after_step runs under it
        # after every step (hardware in the loop publishes the simulation's sensors there).
        self.emulator, self.buses, self.dt, self.clock = emulator, buses, dt, clock
        self.lock = lock or threading.Lock()
        self.after_step = after_step
        self.frames = 0
        self.send_errors = 0
        self.steps = 0
        self.dropped_steps = 0  # steps given up when far behind the wall clock

    def serve_once(self) -> int:
        """Answer every frame waiting on the buses; returns how many were handled."""
        handled = 0
        for name, bus in self.buses.items():
            replies = []
            while (msg := bus.recv(timeout=0.0)) is not None:
                if msg.is_error_frame or msg.is_remote_frame:
                    continue
                reply = self.emulator.on_frame(name, msg.arbitration_id, bytes(msg.data), self.clock())
                handled += 1
                if reply is not None:
                    replies.append(can.Message(arbitration_id=MASTER_ID, is_extended_id=False, data=reply))
            self._send(bus, replies)
        self.frames += handled
        return handled

    def _send(self, bus: can.BusABC, replies: list[can.Message]) -> None:
        """The replies to the frames just read, in one datagram where the bus batches."""
        if not replies:
            return
        try:
            send_frames(bus, replies)
        except can.CanError:
            self.send_errors += 1  # nobody listening yet, or a full queue: the host sees missed replies

    def run(self, stop: threading.Event) -> None:
        """Until stop: serve frames as they come, step the dynamics every dt (wall clock)."""
        next_step = self.clock()
        buses = list(self.buses.values())
        while not stop.is_set():
            with self.lock:
                self.serve_once()
            now = self.clock()
            if now >= next_step:
                with self.lock:
                    self.emulator.step(now, self.dt)
                    if self.after_step is not None:
                        self.after_step()
                self.steps += 1
                next_step += self.dt
                if now - next_step > 0.1:  # far behind (machine busy): do not replay the backlog
                    self.dropped_steps += round((now - next_step) / self.dt)
                    next_step = now
            # always some wait, even when behind: under SCHED_FIFO a thread that catches up
            # without blocking holds its core from the graph's other threads for as long
            wait_readable(buses, max(EMULATOR_MIN_WAIT, min(next_step - self.clock(), 0.002)))


class PacedEmulatorLoop(EmulatorLoop):
    """EmulatorLoop whose physics advances per command cycle (Pacing); its clock is the
    simulated time, so the firmware's 25 ms watchdog counts simulated time."""

    def __init__(self, emulator: MotorEmulator, buses: dict[str, can.BusABC], dt: float,
                 sim_clock: Callable[[], float], pacing: Pacing, lock: threading.Lock | None = None,
                 after_step: Callable[[], None] | None = None) -> None:
        super().__init__(emulator, buses, dt, sim_clock, lock, after_step)
        self.pacing = pacing
        self.gated_cycles = 0  # complete cycles that found the simulation waiting for the policy
        self.idle_advances = 0  # cycles stepped by the idle timeout

    def _step(self, steps: int) -> None:
        with self.lock:
            for _ in range(steps):
                self.emulator.step(self.clock(), self.dt)
                self.steps += 1
                if self.after_step is not None:
                    self.after_step()

    def run(self, stop: threading.Event) -> None:
        """Until stop: answer frames at once; step physics per complete cycle (see Pacing)."""
        frames, last_advance = 0, time.monotonic()
        buses = list(self.buses.values())
        while not stop.is_set():
            with self.lock:
                frames += self.serve_once()
            if frames >= self.pacing.frames_per_cycle:
                # cycles that arrive while the policy is behind do not turn into simulated time later
                frames = 0
                if self.pacing.may_step():
                    self._step(self.pacing.steps_per_cycle)
                    last_advance = time.monotonic()
                else:
                    self.gated_cycles += 1
            if time.monotonic() - last_advance >= self.pacing.idle_timeout:
                self.idle_advances += 1
                self._step(self.pacing.idle_steps)
                last_advance = time.monotonic()
            wait_readable(buses, 0.002)
