"""ROS 2 launch file for stock installs: the same graph as `launch_graph`, from config/graph.yaml.

    ros2 launch humanoid_common graph.launch.py bridge:=sim state_source:=estimator

Reads the graph through humanoid_common.graph.load_graph, so the graph is described once.
"""

from __future__ import annotations

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from humanoid_common.graph import load_graph


def _nodes(context, *args, **kwargs):  # type: ignore[no-untyped-def]
    graph = load_graph(
        bridge=LaunchConfiguration("bridge").perform(context),
        state_source=LaunchConfiguration("state_source").perform(context),
    )
    actions = []
    for spec in graph.nodes:
        sim_time = spec.sim_time(graph.use_sim_time)
        parameters = [str(p) for p in spec.params] + [dict(spec.parameters, use_sim_time=sim_time)]
        actions.append(Node(
            package=spec.package, executable=spec.executable, name=spec.name, namespace=graph.namespace or None,
            parameters=parameters, remappings=list(spec.remaps), arguments=list(spec.arguments), output="screen",
            additional_env=graph.node_environment(),
        ))
    return actions


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument("bridge", default_value="sim", description="sim | can"),
        DeclareLaunchArgument("state_source", default_value="estimator", description="estimator | ground_truth"),
        OpaqueFunction(function=_nodes),
    ])
