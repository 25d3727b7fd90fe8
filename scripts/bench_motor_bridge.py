#!/usr/bin/env python3
"""Benchmark of the CAN motor bridge over the cross-process test transport (UDP on 127.0.0.1).

    python scripts/bench_motor_bridge.py [--seconds 5] [--rates 500 1000]

For each rate: the bridge's loop (runner.BridgeLoop + state_machine.BridgeCore, enabled
and holding q_ref) in this process, the emulated motors (runner.EmulatorLoop) in a child
process, the 10 motors on the motor map's 4 buses. Prints the share of cycles in which
every reply arrived before the next cycle started, reply latency (send -> reply received,
median and p99), cycle overruns and the CPU of each side (% of one core, over the measured
cycles); then codec encode/decode throughput.
No ROS is involved (the nodes add their own executor load on top).
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import can
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("humanoid_common", "motor_bridge"):
    sys.path.insert(0, str(ROOT / "src" / pkg))

from motor_bridge import codec  # noqa: E402
from motor_bridge.codec import MotorCommand, MotorRanges  # noqa: E402
from motor_bridge.emulator import MotorEmulator  # noqa: E402
from motor_bridge.motor_map import BusSpec, MotorMap, load_motor_map  # noqa: E402
from motor_bridge.runner import BridgeLoop, EmulatorLoop  # noqa: E402
from motor_bridge.state_machine import BridgeCore, BridgeSettings  # noqa: E402
from motor_bridge.transport import open_bus  # noqa: E402


def with_ports(mmap: MotorMap, ports: list[int]) -> MotorMap:
    """The motor map with its buses on the given loopback ports (two per bus)."""
    buses = {name: BusSpec(name, "udp_loopback", f"{ports[2 * k]}:{ports[2 * k + 1]}")
             for k, name in enumerate(sorted(mmap.buses))}
    return MotorMap(mmap.motors, buses, mmap.transmission, mmap.robot)


def free_ports(n: int) -> list[int]:
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(n)]
    for s in socks:
        s.bind(("127.0.0.1", 0))
    ports = [s.getsockname()[1] for s in socks]
    for s in socks:
        s.close()
    return ports


def serve(ports: list[int]) -> None:
    """Child process: emulate the motors until stdin closes."""
    mmap = with_ports(load_motor_map(), ports)
    buses = {n: open_bus(b, mirrored=True) for n, b in mmap.buses.items()}
    stop = threading.Event()
    loop = EmulatorLoop(MotorEmulator.with_rotors(mmap, mmap.robot.q_ref), buses)
    thread = threading.Thread(target=loop.run, args=(stop,), daemon=True)
    thread.start()
    print("ready", flush=True)
    sys.stdin.read()
    stop.set()
    thread.join()
    for bus in buses.values():
        bus.shutdown()


def bench_rate(rate: float, seconds: float) -> dict[str, float]:
    """Run the bridge loop at `rate` Hz against an emulator process; return the figures."""
    ports = free_ports(8)
    child = subprocess.Popen([sys.executable, __file__, "--serve", *map(str, ports)],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None and child.stdout.readline().strip() == "ready"
        mmap = with_ports(load_motor_map(), ports)
        buses = {n: open_bus(b) for n, b in mmap.buses.items()}
        return _measure(mmap, buses, rate, seconds, child.pid)
    finally:
        if child.stdin is not None:
            child.stdin.close()
        child.wait(timeout=5)


def _cpu_seconds(pid: int) -> float:
    """utime + stime of a process (s), from /proc."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _measure(mmap: MotorMap, buses: dict[str, can.BusABC], rate: float, seconds: float,
             emulator_pid: int) -> dict[str, float]:
    """Read, enable (ramp to q_ref), then time `seconds` of cycles holding q_ref."""
    try:
        core = BridgeCore(mmap, BridgeSettings(rate=rate, enable_ramp_time=0.2, motor_timeout=0.5),
                          time.monotonic())
        ping = _ping(buses["can0"], mmap.motors[mmap.motors_on("can0")[0]].can_id)
        loop = BridgeLoop(core, buses)
        stop = threading.Event()
        loop.run(stop, cycles=int(0.2 * rate))  # warm up, read the motors
        ok, message = core.request("enable", time.monotonic())
        assert ok, message
        loop.run(stop, cycles=loop.stats.cycles + int(0.3 * rate))  # ramp to q_ref
        loop.stats = type(loop.stats)()
        cpu0, emulator0, t0 = time.process_time(), _cpu_seconds(emulator_pid), time.monotonic()
        loop.run(stop, cycles=int(seconds * rate))
        wall = time.monotonic() - t0
        bridge_cpu = (time.process_time() - cpu0) / wall
        emulator_cpu = (_cpu_seconds(emulator_pid) - emulator0) / wall
        lat = np.array(loop.stats.latencies) * 1e3
        return {
            "rate": rate, "cycles": loop.stats.cycles, "state": core.state.value,
            "on_time": loop.stats.complete / loop.stats.cycles,
            "median_ms": float(np.median(lat)), "p99_ms": float(np.percentile(lat, 99)),
            "ping_median_ms": float(np.median(ping)), "ping_p99_ms": float(np.percentile(ping, 99)),
            "replies": len(lat), "missing": 10 * loop.stats.cycles - len(lat), "overruns": loop.stats.overruns,
            "bridge_cpu": 100 * bridge_cpu, "emulator_cpu": 100 * emulator_cpu,
        }
    finally:
        for bus in buses.values():
            bus.shutdown()


def _ping(bus: can.BusABC, can_id: int, n: int = 200) -> np.ndarray:
    """Single-frame round trips (ms) through the emulator: the transport's floor on this machine."""
    out = []
    msg = can.Message(arbitration_id=can_id, is_extended_id=False, data=codec.EXIT_MOTOR_MODE)
    for _ in range(n):
        t0 = time.perf_counter()
        bus.send(msg)
        if bus.recv(timeout=0.1) is not None:
            out.append((time.perf_counter() - t0) * 1e3)
        time.sleep(0.002)
    return np.array(out)


def bench_codec(n: int = 50_000) -> tuple[float, float]:
    """Encode and decode throughput, frames/s."""
    ranges = MotorRanges()
    cmd = MotorCommand(0.3, 0.0, 30.0, 1.0, 0.0)
    t0 = time.perf_counter()
    for _ in range(n):
        codec.encode_command(cmd, ranges)
    t1 = time.perf_counter()
    reply = codec.encode_reply(1, 0.3, 0.1, 2.0, ranges)
    for _ in range(n):
        codec.decode_reply(reply, ranges)
    t2 = time.perf_counter()
    return n / (t1 - t0), n / (t2 - t1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="measured time per rate (s)")
    parser.add_argument("--rates", type=float, nargs="+", default=[500.0, 1000.0], help="cycle rates (Hz)")
    parser.add_argument("--serve", type=int, nargs=8, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve:
        serve(args.serve)
        return
    print("motor_bridge benchmark: 10 motors on 4 buses, bridge loop <-> emulator process, UDP 127.0.0.1")
    for rate in args.rates:
        r = bench_rate(rate, args.seconds)
        print(f"  single-frame round trip (transport + emulator, no bridge): median {r['ping_median_ms']:.3f} ms, "
              f"p99 {r['ping_p99_ms']:.3f} ms")
        print(f"{r['rate']:6.0f} Hz: {r['cycles']} cycles ({r['state']}), all replies on time in "
              f"{100 * r['on_time']:.2f} % of cycles; reply latency median {r['median_ms']:.3f} ms, "
              f"p99 {r['p99_ms']:.3f} ms ({r['replies']} replies, {r['missing']} late or lost); "
              f"overruns {r['overruns']}; CPU bridge {r['bridge_cpu']:.1f} %, emulator {r['emulator_cpu']:.1f} %")
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    enc, dec = bench_codec()
    print(f"codec: encode_command {enc / 1e3:.0f} k frames/s, decode_reply {dec / 1e3:.0f} k frames/s")


if __name__ == "__main__":
    main()
