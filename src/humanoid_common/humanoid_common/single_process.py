"""The whole graph in one process: every node its own rclpy Node, one executor, like a
component container (`launch_graph --single-process`).

Each node gets the command-line arguments the separate process would get (its name,
parameter files, parameters, remaps) as its own `cli_args`; its control thread runs as in
its own process, and its timers and services share one SingleThreadedExecutor. Messages
between the nodes still go through DDS, which delivers them inside the process (no
cross-process wake-up). The default graph stays one process per node: a node that crashes
here takes the whole graph with it, and all Python shares one interpreter lock.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import sys
from pathlib import Path
from typing import Any

# (package, executable) -> the node class its executable runs
COMPONENTS: dict[tuple[str, str], str] = {
    ("mujoco_sim_bridge", "sim_bridge"): "mujoco_sim_bridge.sim_node:SimBridgeNode",
    ("motor_bridge", "motor_bridge"): "motor_bridge.bridge_node:MotorBridgeNode",
    ("state_estimator", "state_estimator"): "state_estimator.estimator_node:StateEstimatorNode",
    ("lip_footstep_planner", "footstep_planner"): "lip_footstep_planner.planner_node:PlannerNode",
    ("rl_locomotion_policy", "policy"): "rl_locomotion_policy.policy_node:PolicyNode",
}


def component_class(package: str, executable: str) -> Any:
    """The node class of an executable; ValueError if it cannot run in one process."""
    target = COMPONENTS.get((package, executable))
    if target is None:
        known = ", ".join(f"{p}/{e}" for p, e in COMPONENTS)
        raise ValueError(f"{package}/{executable} cannot run in the single process (known: {known})")
    module, name = target.split(":")
    return getattr(importlib.import_module(module), name)


def run(graph: Any) -> int:
    """Start every node of the graph here and spin until SIGINT/SIGTERM; the exit status."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from humanoid_common.ros_io import CONFIGURATION_ERRORS, log_scheduling, refuse_parameter_changes
    from humanoid_common.scheduling import raise_process_priority

    classes = [component_class(n.package, n.executable) for n in graph.nodes]  # before anything starts
    rclpy.init()
    nodes: list[Any] = []
    status = 0
    try:
        for spec, cls in zip(graph.nodes, classes, strict=True):
            args = spec.ros_args(graph.namespace, graph.use_sim_time)
            nodes.append(cls(cli_args=args[args.index("--ros-args"):], use_global_arguments=False))
            refuse_parameter_changes(nodes[-1])
        priority_problem = raise_process_priority()  # every thread the nodes started; later ones inherit it
        log_scheduling(nodes[0], priority_problem)
        gc.freeze()  # as ros_io.run_node: no full collection over the start-up heap mid-run
        executor = SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (SystemExit, RuntimeError, *CONFIGURATION_ERRORS) as err:  # as run_node treats a configuration error
        print(f"single_process: a node could not start: {err}", file=sys.stderr)
        status = 1
    finally:
        # the robot interface last, as launch_graph stops it: it damps the motors on its way down
        interface = {id(n) for n, spec in zip(nodes, graph.nodes, strict=False) if spec.robot_interface}
        for node in sorted(reversed(nodes), key=lambda n: id(n) in interface):
            close = getattr(node, "close", None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return status


def main(argv: list[str] | None = None) -> int:
    from humanoid_common.graph import GraphError, load_graph
    from humanoid_common.launcher import parse_overrides

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--graph", type=Path, default=None)
    parser.add_argument("--bridge", choices=("sim", "can"), default=None)
    parser.add_argument("--state-source", choices=("estimator", "ground_truth"), default=None)
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="NODE.PARAM=VALUE")
    args = parser.parse_args(argv)
    try:
        graph = load_graph(args.graph, args.bridge, parse_overrides(args.overrides), args.state_source)
        return run(graph)
    except (GraphError, ValueError) as err:
        print(f"single_process: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
