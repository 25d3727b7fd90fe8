"""The node graph description (config/graph.yaml), parsed and validated.

Used by the launcher here and by launch/graph.launch.py on a stock ROS install, so the
graph is described once.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from humanoid_common.paths import config_dir
from humanoid_common.scheduling import MAX_RT_PRIORITY, RT_PRIORITY_ENV

BRIDGES = ("sim", "can")
# Fast DDS reads its participant profile (transports) from the file this variable names
DDS_PROFILE_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
STATE_SOURCES = ("estimator", "ground_truth")


@dataclass(frozen=True)
class NodeSpec:
    """One process of the graph."""

    name: str
    package: str
    executable: str
    params: tuple[Path, ...] = ()
    remaps: tuple[tuple[str, str], ...] = ()
    arguments: tuple[str, ...] = ()
    parameters: dict[str, object] = field(default_factory=dict)
    # A node that may finish (e.g. a scripted driver); its exit status ends the graph.
    finishes_graph: bool = False
    # The robot interface (an entry for one `bridge:` choice: the simulator, motor_bridge):
    # stopped last, after the nodes that command it, so it damps the robot on its way down.
    robot_interface: bool = False
    # Per-node override of the graph's use_sim_time. The clock source (the simulator) must
    # say false: on its own /clock its timers would wait for a clock only they advance.
    use_sim_time: bool | None = None

    def sim_time(self, graph_default: bool) -> bool:
        """Whether this node runs on /clock: its own setting, else the graph's."""
        return graph_default if self.use_sim_time is None else self.use_sim_time

    def ros_args(self, namespace: str = "", use_sim_time: bool = False) -> list[str]:
        """Command-line arguments the way `ros2 run` passes them (use_sim_time: the graph's)."""
        args = [*self.arguments, "--ros-args", "-r", f"__node:={self.name}"]
        if namespace:
            args += ["-r", f"__ns:={namespace}"]
        for path in self.params:
            args += ["--params-file", str(path)]
        for key, value in self.parameters.items():
            args += ["-p", f"{key}:={_param_literal(value)}"]
        if self.sim_time(use_sim_time):
            args += ["-p", "use_sim_time:=true"]
        for src, dst in self.remaps:
            args += ["-r", f"{src}:={dst}"]
        return args


def _param_literal(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


@dataclass(frozen=True)
class Graph:
    nodes: tuple[NodeSpec, ...]
    use_sim_time: bool
    namespace: str
    # SCHED_FIFO priority of every node process (humanoid_common.scheduling); 0: none
    realtime_priority: int = 0
    # Fast DDS profile (transports) of every node process; None: the middleware's defaults
    dds_profile: Path | None = None

    def node_environment(self) -> dict[str, str]:
        """What every node process gets in its environment beside the launcher's own."""
        env = {RT_PRIORITY_ENV: str(self.realtime_priority)} if self.realtime_priority else {}
        if self.dds_profile is not None:
            env[DDS_PROFILE_ENV] = str(self.dds_profile)
        return env


class GraphError(ValueError):
    """A graph file that cannot be launched; the message names the entry."""


def load_graph(
    path: Path | None = None,
    bridge: str | None = None,
    overrides: dict[str, dict[str, object]] | None = None,
    state_source: str | None = None,
) -> Graph:
    """Parse graph.yaml, keep the nodes for the chosen bridge and state source, attach overrides.

    overrides maps a node name to extra parameters (``-p``), e.g. from the command line.
    An entry with `bridge:` or `state_source:` starts only for that choice; an entry's
    `ground_truth_remaps:` apply when the state source is the simulator's ground truth.
    """
    path = path or config_dir() / "graph.yaml"
    with open(path, encoding="utf-8") as f:
        raw = yaml.safe_load(f) or {}
    bridge = bridge or raw.get("bridge", "sim")
    if bridge not in BRIDGES:
        raise GraphError(f"{path}: bridge {bridge!r} is not one of {BRIDGES}")
    state_source = state_source or raw.get("state_source", "estimator")
    if state_source not in STATE_SOURCES:
        raise GraphError(f"{path}: state_source {state_source!r} is not one of {STATE_SOURCES}")
    overrides = overrides or {}
    nodes = []
    for i, entry in enumerate(raw.get("nodes", [])):
        where = f"{path}: nodes[{i}]"
        for key in ("name", "package", "executable"):
            if key not in entry:
                raise GraphError(f"{where}: missing {key!r}")
        if entry.get("bridge") not in (None, bridge) or entry.get("state_source") not in (None, state_source):
            continue
        params = tuple(_resolve_param_file(path, p, where) for p in entry.get("params", []))
        remaps = dict(entry.get("remaps") or {})
        if state_source == "ground_truth":
            remaps.update(entry.get("ground_truth_remaps") or {})
        nodes.append(
            NodeSpec(
                name=entry["name"],
                package=entry["package"],
                executable=entry["executable"],
                params=params,
                remaps=tuple((str(k), str(v)) for k, v in remaps.items()),
                arguments=tuple(str(a) for a in entry.get("arguments", [])),
                parameters={**(entry.get("parameters") or {}), **overrides.get(entry["name"], {})},
                finishes_graph=bool(entry.get("finishes_graph", False)),
                robot_interface="bridge" in entry,
                use_sim_time=None if entry.get("use_sim_time") is None else bool(entry["use_sim_time"]),
            )
        )
    unknown = set(overrides) - {n.name for n in nodes}
    if unknown:
        raise GraphError(f"{path}: parameter override for unknown node(s) {sorted(unknown)}")
    names = [n.name for n in nodes]
    if len(set(names)) != len(names):
        raise GraphError(f"{path}: duplicate node names in {names}")
    use_sim_time = _graph_sim_time(raw.get("use_sim_time", False), bridge, path)
    return Graph(
        nodes=tuple(nodes),
        use_sim_time=use_sim_time,
        namespace=str(raw.get("namespace", "")),
        realtime_priority=_realtime_priority(raw.get("realtime_priority", 0), use_sim_time, path),
        dds_profile=_dds_profile(raw.get("dds_profile"), path),
    )


def _dds_profile(value: object, path: Path) -> Path | None:
    """dds_profile: a Fast DDS XML file, relative to the graph file's folder or absolute; null: none."""
    if value is None:
        return None
    if not isinstance(value, str) or not value:
        raise GraphError(f"{path}: dds_profile must be a file name, got {value!r}")
    profile = (path.parent / value).resolve()
    if not profile.is_file():
        raise GraphError(f"{path}: dds_profile {value!r}: no such file {profile}")
    return profile


def _realtime_priority(value: object, use_sim_time: bool, path: Path) -> int:
    """realtime_priority: an integer 0..MAX_RT_PRIORITY, for a graph on the wall clock only
    (a lockstep simulator steps as fast as it can: under SCHED_FIFO it would starve the machine)."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_RT_PRIORITY:
        raise GraphError(f"{path}: realtime_priority must be an integer 0..{MAX_RT_PRIORITY}, got {value!r}")
    if value and use_sim_time:
        raise GraphError(f"{path}: realtime_priority is for a graph on the wall clock, not one on use_sim_time")
    return value


def _graph_sim_time(value: object, bridge: str, path: Path) -> bool:
    """use_sim_time: a bool, or a mapping per bridge ({sim: true, can: false}: hardware has no /clock)."""
    if isinstance(value, dict):
        if bridge not in value:
            raise GraphError(f"{path}: use_sim_time has no entry for bridge {bridge!r}")
        value = value[bridge]
    if not isinstance(value, bool):
        raise GraphError(f"{path}: use_sim_time must be true/false or a mapping per bridge, got {value!r}")
    return value


def _resolve_param_file(graph_path: Path, name: str, where: str) -> Path:
    candidate = Path(name)
    if not candidate.is_absolute():
        candidate = graph_path.parent / name
    if not candidate.is_file():
        raise GraphError(f"{where}: parameter file {name!r} not found at {candidate}")
    return candidate


def find_executable(package: str, executable: str) -> Path:
    """Resolve lib/<package>/<executable> through the ament index, as `ros2 run` does."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = Path(get_package_prefix(package))
    except PackageNotFoundError as err:
        prefixes = os.environ.get("AMENT_PREFIX_PATH", "")
        raise GraphError(f"package {package!r} not found in the ament index (AMENT_PREFIX_PATH={prefixes!r})") from err
    path = prefix / "lib" / package / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise GraphError(f"package {package!r} has no executable {executable!r} (looked for {path})")
    return path


def validate_executables(graph: Graph) -> dict[str, Path]:
    """Resolve every node's executable before anything starts; GraphError names the entry."""
    resolved = {}
    for node in graph.nodes:
        try:
            resolved[node.name] = find_executable(node.package, node.executable)
        except GraphError as err:
            raise GraphError(f"graph node {node.name!r}: {err}") from err
    return resolved
