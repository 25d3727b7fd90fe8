"""Graph YAML validation and the launcher's parameter overrides."""

from __future__ import annotations

from pathlib import Path

import pytest

from humanoid_common.graph import DDS_PROFILE_ENV, GraphError, load_graph, validate_executables
from humanoid_common.launcher import parse_overrides
from humanoid_common.paths import config_dir
from humanoid_common.scheduling import RT_PRIORITY_ENV


def _write(tmp_path: Path, body: str) -> Path:
    (tmp_path / "p.yaml").write_text("/**:\n  ros__parameters: {}\n")
    path = tmp_path / "graph.yaml"
    path.write_text(body)
    return path


def test_default_graph_selects_nodes_by_bridge() -> None:
    sim = {n.name for n in load_graph(bridge="sim").nodes}
    can = {n.name for n in load_graph(bridge="can").nodes}
    assert "sim_bridge" in sim and "motor_bridge" not in sim
    assert "motor_bridge" in can and "sim_bridge" not in can
    assert {"state_estimator", "footstep_planner", "policy"} <= sim & can


def test_ros_args_follow_ros2_run_conventions(tmp_path: Path) -> None:
    path = _write(tmp_path, "nodes:\n  - {name: a, package: p, executable: e, params: [p.yaml], remaps: {x: y}}\n")
    node = load_graph(path, overrides={"a": {"rate": 5}}).nodes[0]
    args = node.ros_args(namespace="robot1", use_sim_time=True)
    assert args[:3] == ["--ros-args", "-r", "__node:=a"]
    assert ["-r", "__ns:=robot1"] == args[3:5]
    assert "--params-file" in args and "rate:=5" in args and "x:=y" in args and "use_sim_time:=true" in args


def test_unknown_package_is_rejected_naming_the_entry(tmp_path: Path) -> None:
    path = _write(tmp_path, "nodes:\n  - {name: ghost, package: no_such_pkg, executable: e}\n")
    with pytest.raises(GraphError, match=r"'ghost'.*no_such_pkg"):
        validate_executables(load_graph(path))


def test_unknown_executable_is_rejected_naming_the_entry(tmp_path: Path) -> None:
    path = _write(tmp_path, "nodes:\n  - {name: odd, package: humanoid_common, executable: nope}\n")
    with pytest.raises(GraphError, match=r"'odd'.*no executable 'nope'"):
        validate_executables(load_graph(path))


def test_missing_keys_and_param_files_are_named(tmp_path: Path) -> None:
    with pytest.raises(GraphError, match=r"nodes\[0\]: missing 'executable'"):
        load_graph(_write(tmp_path, "nodes:\n  - {name: a, package: p}\n"))
    with pytest.raises(GraphError, match=r"missing\.yaml"):
        load_graph(_write(tmp_path, "nodes:\n  - {name: a, package: p, executable: e, params: [missing.yaml]}\n"))
    with pytest.raises(GraphError, match="unknown node"):
        load_graph(_write(tmp_path, "nodes: []\n"), overrides={"x": {"a": 1}})


def test_realtime_priority_reaches_every_node_of_a_wall_clock_graph_only(tmp_path: Path) -> None:
    node = "nodes:\n  - {name: a, package: p, executable: e}\n"
    assert load_graph().realtime_priority > 0  # the default graph runs in real time
    assert load_graph(_write(tmp_path, "realtime_priority: 25\n" + node)).node_environment() == {
        RT_PRIORITY_ENV: "25"}
    assert load_graph(_write(tmp_path, node)).node_environment() == {}
    for value in ("-1", "50", "high", "true", "2.5"):
        with pytest.raises(GraphError, match="realtime_priority must be an integer"):
            load_graph(_write(tmp_path, f"realtime_priority: {value}\n" + node))
    with pytest.raises(GraphError, match="wall clock"):
        load_graph(_write(tmp_path, "use_sim_time: true\nrealtime_priority: 25\n" + node))


def test_parse_overrides() -> None:
    assert parse_overrides(["policy.mode=ground_truth", "sim_bridge.rate=500"]) == {
        "policy": {"mode": "ground_truth"}, "sim_bridge": {"rate": 500}}
    with pytest.raises(GraphError, match=r"NODE\.PARAM=VALUE"):
        parse_overrides(["policy=1"])


def test_ground_truth_state_source_drops_the_estimator_and_remaps() -> None:
    graph = load_graph(bridge="sim", state_source="ground_truth")
    names = {n.name for n in graph.nodes}
    assert "state_estimator" not in names
    policy = next(n for n in graph.nodes if n.name == "policy")
    assert ("odom", "ground_truth/odom") in policy.remaps and ("feet", "ground_truth/feet") in policy.remaps
    default = load_graph(bridge="sim")
    assert "state_estimator" in {n.name for n in default.nodes}
    assert ("odom", "ground_truth/odom") not in next(n for n in default.nodes if n.name == "policy").remaps
    with pytest.raises(GraphError, match="state_source"):
        load_graph(state_source="oracle")


def test_dds_profile_reaches_every_node_and_must_exist(tmp_path: Path) -> None:
    node = "nodes:\n  - {name: a, package: p, executable: e}\n"
    profile = tmp_path / "profile.xml"
    profile.write_text("<dds/>\n")
    assert load_graph(_write(tmp_path, "dds_profile: profile.xml\n" + node)).node_environment() == {
        DDS_PROFILE_ENV: str(profile.resolve())}
    shipped = (config_dir() / "fastdds_loopback.xml").resolve()
    for graph, bridge in (("graph.yaml", "sim"), ("graph.yaml", "can"), ("graph_demo.yaml", "sim"),
                          ("graph_can_bench.yaml", "can")):
        assert load_graph(config_dir() / graph, bridge=bridge).dds_profile == shipped, graph
    with pytest.raises(GraphError, match="no such file"):
        load_graph(_write(tmp_path, "dds_profile: absent.xml\n" + node))
    with pytest.raises(GraphError, match="dds_profile must be a file name"):
        load_graph(_write(tmp_path, "dds_profile: 3\n" + node))
