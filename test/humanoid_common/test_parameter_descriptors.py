"""Every parameter of every node carries a ParameterDescriptor: a one-line description, read_only
(a run-time change is refused), and a range where the number has a physical bound. Each node is
built in this process with its config/*.yaml as overrides (as the launcher passes it), so the
configured values lie in the ranges; so must the graphs' `parameters:`. An override outside a
range stops the start naming the parameter, and so does one of the wrong type."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import rclpy
import yaml
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter

from humanoid_common.paths import config_file

pytestmark = pytest.mark.ros

BUILT_IN = {"use_sim_time", "start_type_description_service"}  # rclpy's own
# numbers with no physical bound (coordinates, offsets, thresholds of either sign): no range
UNBOUNDED = {
    "state_estimator": {"contact_height_threshold", "ground_height"},
    "sim_bridge": {"terrain.origin_x", "terrain.origin_y", "terrain.gap_start"},
    "motor_bridge": {"temperature_offset"},
}
# node under test: (package, executable) in the graphs, its parameter file in config/
NODES: dict[str, tuple[tuple[str, str], str | None]] = {
    "footstep_planner": (("lip_footstep_planner", "footstep_planner"), "lip_footstep_planner.yaml"),
    "state_estimator": (("state_estimator", "state_estimator"), "state_estimator.yaml"),
    "policy": (("rl_locomotion_policy", "policy"), "rl_locomotion_policy.yaml"),
    "sim_bridge": (("mujoco_sim_bridge", "sim_bridge"), "mujoco_sim_bridge.yaml"),
    "motor_bridge": (("motor_bridge", "motor_bridge"), None),  # a private copy of motor_bridge.yaml
    "motor_emulator": (("motor_bridge", "motor_emulator"), None),
    "teleop_keyboard": (("humanoid_common", "teleop_keyboard"), None),
}
GRAPHS = ("graph.yaml", "graph_demo.yaml", "graph_can_bench.yaml")


def _flatten(tree: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _params_file(path: Path) -> dict[str, Any]:
    """The `/**` section of a ROS parameter file, flat (nested keys joined by dots)."""
    raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    return _flatten(raw["/**"]["ros__parameters"])


def _build(name: str, context: Context, tmp_path: Path) -> tuple[Node, Callable[[], None]]:
    """The node `name` in `context` with its parameter file as overrides; (node, close)."""
    (_, file) = NODES[name]
    values = _params_file(config_file(file)) if file else {}
    if name in ("motor_bridge", "motor_emulator"):
        from motor_bridge.testing import private_motor_config

        path = private_motor_config(tmp_path)  # its own loopback ports: tests and graphs may run beside it
        values = {**_params_file(path), "config_file": str(path)}
    if name == "policy":
        values["autostart"] = "none"  # nothing to start: no inputs here
    kwargs: dict[str, Any] = {"context": context,
                              "parameter_overrides": [Parameter(k, value=v) for k, v in values.items()]}
    if name == "teleop_keyboard":
        from humanoid_common.teleop_keyboard import TeleopLoop

        loop = TeleopLoop(**kwargs)
        return loop.node, loop.close
    node: Any
    if name == "footstep_planner":
        from lip_footstep_planner.planner_node import PlannerNode

        node = PlannerNode(**kwargs)
    elif name == "state_estimator":
        from state_estimator.estimator_node import StateEstimatorNode

        node = StateEstimatorNode(**kwargs)
    elif name == "policy":
        from rl_locomotion_policy.policy_node import PolicyNode

        node = PolicyNode(**kwargs)
    elif name == "sim_bridge":
        from mujoco_sim_bridge.sim_node import SimBridgeNode

        node = SimBridgeNode(**kwargs)
    elif name == "motor_bridge":
        from motor_bridge.bridge_node import MotorBridgeNode

        node = MotorBridgeNode(**kwargs)
    else:
        from motor_bridge.emulator_node import MotorEmulatorNode

        node = MotorEmulatorNode(**kwargs)

    def close() -> None:
        node.close()
        node.destroy_node()

    return node, close


@pytest.fixture
def context(domain_id: int) -> Iterator[Context]:
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    yield ctx
    rclpy.shutdown(context=ctx)


def _range(descriptor: ParameterDescriptor) -> tuple[float, float] | None:
    ranges = descriptor.floating_point_range or descriptor.integer_range
    return (ranges[0].from_value, ranges[0].to_value) if ranges else None


def _graph_parameters(package_executable: tuple[str, str]) -> list[tuple[str, str, Any]]:
    """(graph file, parameter, value) of every `parameters:` entry of a node of that executable."""
    found = []
    for graph in GRAPHS:
        for entry in yaml.safe_load(config_file(graph).read_text(encoding="utf-8"))["nodes"]:
            if (entry["package"], entry["executable"]) == package_executable:
                found += [(graph, k, v) for k, v in _flatten(entry.get("parameters") or {}).items()]
    return found


@pytest.mark.parametrize("name", sorted(NODES))
def test_every_parameter_is_described_read_only_and_ranged(name: str, context: Context, tmp_path: Path) -> None:
    node, close = _build(name, context, tmp_path)
    try:
        names = sorted(n for n in node.get_parameters_by_prefix("") if n not in BUILT_IN)
        assert names, f"{name} declares no parameters"
        unbounded = UNBOUNDED.get(name, set())
        assert unbounded <= set(names), f"UNBOUNDED names parameters {name} does not declare"
        descriptors = dict(zip(names, node.describe_parameters(names), strict=True))
        for parameter, d in descriptors.items():
            assert d.description.strip() and "\n" not in d.description, f"{name}.{parameter}: no one-line description"
            assert d.read_only, f"{name}.{parameter} is not read_only (run-time changes are refused)"
            value = node.get_parameter(parameter).value
            numeric = node.get_parameter(parameter).type_.value in (ParameterType.PARAMETER_INTEGER,
                                                                     ParameterType.PARAMETER_DOUBLE)
            bounds = _range(d)
            if numeric and parameter not in unbounded:
                assert bounds is not None, f"{name}.{parameter} = {value!r} has no range"
                assert bounds[0] <= value <= bounds[1], f"{name}.{parameter} = {value!r} outside {bounds}"
            elif numeric:
                assert bounds is None, f"{name}.{parameter} has a range: take it off UNBOUNDED"
        for graph, parameter, value in _graph_parameters(NODES[name][0]):
            bounds = _range(descriptors[parameter])
            if bounds is not None and not isinstance(value, (bool, str)):
                assert bounds[0] <= value <= bounds[1], f"{graph}: {name}.{parameter} = {value!r} outside {bounds}"
    finally:
        close()


def test_an_override_only_the_range_refuses_stops_the_start_naming_it(context: Context) -> None:
    """terrain.seed of a flat terrain is drawn from by nothing: only its range refuses -1."""
    from mujoco_sim_bridge.sim_node import SimBridgeNode

    overrides = [Parameter("timing_mode", value="lockstep"), Parameter("terrain.seed", value=-1)]
    with pytest.raises(ValueError, match=r"parameter terrain\.seed must be in \[0, inf\], got -1"):
        SimBridgeNode(context=context, parameter_overrides=overrides)


def test_an_override_out_of_range_keeps_the_nodes_own_reason(context: Context) -> None:
    from lip_footstep_planner.planner_node import PlannerNode

    with pytest.raises(ValueError, match="foot_radius must be finite and >= 0, got nan"):
        PlannerNode(context=context, parameter_overrides=[Parameter("foot_radius", value=math.nan)])


def _wait_exit(node: Any, timeout: float = 60.0) -> int:
    end = time.monotonic() + timeout
    while node.alive() and time.monotonic() < end:
        time.sleep(0.1)
    assert not node.alive(), node.log()
    return int(node.proc.returncode)


@pytest.mark.parametrize(("package", "executable", "override", "said"), [
    ("mujoco_sim_bridge", "sim_bridge", "terrain.seed:=-1", "terrain.seed must be in [0, inf]"),
    ("lip_footstep_planner", "footstep_planner", "rate:=fast", "rate"),  # a string for a number
    ("state_estimator", "state_estimator", "publish_rate:=true", "publish_rate"),
])
def test_a_bad_override_ends_the_process_with_status_2_naming_it(start_node: Any, package: str, executable: str,
                                                                 override: str, said: str) -> None:
    node = start_node(package, executable, ros_args=["-p", override])
    assert _wait_exit(node) == 2, node.log()
    assert "cannot start" in node.log() and said in node.log() and "Traceback" not in node.log(), node.log()
