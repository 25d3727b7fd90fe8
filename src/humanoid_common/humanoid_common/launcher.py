"""Start the node graph as separate processes, the way `ros2 run` would, and supervise them.

    launch_graph [--graph FILE] [--bridge sim|can] [--state-source estimator|ground_truth]
                 [--set NODE.PARAM=VALUE ...] [--single-process]

Every node runs as its own process (executable resolved through the ament index, with
--ros-args). Logs are streamed prefixed by node name. Ctrl-C (SIGINT/SIGTERM) stops all
nodes cleanly; if a node dies, the others are stopped and the launcher exits non-zero.
--single-process runs every node in one process instead (humanoid_common.single_process),
supervised the same way under the name `graph`.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import yaml

from humanoid_common.graph import Graph, GraphError, load_graph, validate_executables

STOP_TIMEOUT_S = 5.0
SINGLE_PROCESS_NAME = "graph"  # the process of --single-process


def parse_overrides(items: list[str]) -> dict[str, dict[str, object]]:
    """['policy.mode=ground_truth'] -> {'policy': {'mode': 'ground_truth'}} (values parsed as YAML)."""
    out: dict[str, dict[str, object]] = {}
    for item in items:
        key, sep, value = item.partition("=")
        node, dot, param = key.partition(".")
        if not sep or not dot or not node or not param:
            raise GraphError(f"--set {item!r}: expected NODE.PARAM=VALUE")
        out.setdefault(node, {})[param] = yaml.safe_load(value)
    return out


def _stream(name: str, pipe, width: int) -> None:  # type: ignore[no-untyped-def]
    for line in iter(pipe.readline, ""):
        sys.stdout.write(f"[{name:<{width}}] {line}")
        sys.stdout.flush()


class Supervisor:
    """Owns the node processes of one graph."""

    def __init__(self, graph: Graph, executables: dict[str, Path], single_process: list[str] | None = None) -> None:
        """single_process: the graph's arguments for humanoid_common.single_process, to run
        every node in one process; None: one process per node."""
        self.graph = graph
        self.executables = executables
        self.single_process = single_process
        self.procs: dict[str, subprocess.Popen] = {}
        self._stopping = threading.Event()

    def commands(self) -> dict[str, list[str]]:
        """Process name -> command line."""
        if self.single_process is not None:
            return {SINGLE_PROCESS_NAME: [sys.executable, "-m", "humanoid_common.single_process", *self.single_process]}
        return {node.name: [str(self.executables[node.name]), *node.ros_args(self.graph.namespace,
                                                                             self.graph.use_sim_time)]
                for node in self.graph.nodes}

    def start(self) -> None:
        commands = self.commands()
        width = max(len(name) for name in commands)
        env = {**os.environ, **self.graph.node_environment()}
        for name, cmd in commands.items():
            proc = subprocess.Popen(
                cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1,
                start_new_session=True, env=env,
            )
            self.procs[name] = proc
            threading.Thread(target=_stream, args=(name, proc.stdout, width), daemon=True).start()
            print(f"[launch] started {name}: {' '.join(cmd)} (pid {proc.pid})", flush=True)

    def wait(self) -> int:
        """Block until a node exits or stop() is called; return the graph's exit status."""
        finishers = {n.name for n in self.graph.nodes if n.finishes_graph}
        while not self._stopping.is_set():
            for name, proc in self.procs.items():
                code = proc.poll()
                if code is None:
                    continue
                if name in finishers:
                    print(f"[launch] {name} finished with status {code}; stopping the graph", flush=True)
                    self.stop()
                    return code
                print(f"[launch] {name} died with status {code}; stopping the graph", flush=True)
                self.stop()
                return code or 1
            time.sleep(0.05)
        return 0

    def stop(self) -> None:
        """SIGINT to the nodes that command the robot, then to the robot interface (it damps
        the motors on its way down: motor_bridge's shutdown_damping_time); each stage gets
        STOP_TIMEOUT_S before SIGKILL."""
        self._stopping.set()
        interface = {n.name for n in self.graph.nodes if n.robot_interface}
        first = {k: p for k, p in self.procs.items() if k not in interface}
        self._stop_stage(first)
        self._stop_stage({k: p for k, p in self.procs.items() if k not in first})

    def _stop_stage(self, procs: dict[str, subprocess.Popen]) -> None:
        for proc in procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        deadline = time.monotonic() + STOP_TIMEOUT_S
        for name, proc in procs.items():
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                print(f"[launch] {name} ignored SIGINT; killing it", flush=True)
                proc.kill()
                proc.wait()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--graph", type=Path, default=None, help="graph YAML (default: config/graph.yaml)")
    parser.add_argument("--bridge", choices=("sim", "can"), default=None, help="which bridge to start")
    parser.add_argument("--state-source", choices=("estimator", "ground_truth"), default=None,
                        help="base state from the estimator (default) or the simulator's ground truth")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="NODE.PARAM=VALUE")
    parser.add_argument("--check", action="store_true", help="validate the graph and exit")
    parser.add_argument("--single-process", action="store_true",
                        help="every node in one process (one executor, like a component container)")
    args = parser.parse_args(argv)
    try:
        graph = load_graph(args.graph, args.bridge, parse_overrides(args.overrides), args.state_source)
        executables = validate_executables(graph)
    except (GraphError, FileNotFoundError) as err:
        print(f"[launch] error: {err}", file=sys.stderr)
        return 2
    if args.check:
        for node in graph.nodes:
            print(f"{node.name}: {executables[node.name]}")
        return 0
    # the single process parses the same graph arguments
    single = [a for a in (sys.argv[1:] if argv is None else argv) if a != "--single-process"]
    supervisor = Supervisor(graph, executables, single if args.single_process else None)

    def on_signal(signum: int, _frame: object) -> None:
        print(f"[launch] received signal {signum}; stopping", flush=True)
        supervisor.stop()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    supervisor.start()
    return supervisor.wait()


if __name__ == "__main__":
    sys.exit(main())
