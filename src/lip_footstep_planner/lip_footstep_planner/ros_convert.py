"""Message <-> array conversions for the planner node. Every decoder raises ValueError
naming the problem, so the node can reject a malformed message without crashing.

Frames: everything is in the odom frame (contract: odom's twist is in the odom frame,
not in child_frame_id as REP-105 would have it; the contract is what the estimator follows).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import Point, Pose, PoseArray, Quaternion
from nav_msgs.msg import Odometry
from std_msgs.msg import ColorRGBA, Float32MultiArray
from visualization_msgs.msg import Marker, MarkerArray

from humanoid_common import contract, geometry
from humanoid_common.geometry import rigid_offset_com
from lip_footstep_planner.terrain import HeightMap


@dataclass(frozen=True)
class BaseState:
    """The CoM from odometry, odom frame: position (3,) m, velocity (3,) m/s, base yaw rad."""

    com: np.ndarray
    com_vel: np.ndarray
    yaw: float


def unit_wxyz(q: np.ndarray) -> np.ndarray:
    """ROS (x, y, z, w) quaternions (..., 4) as unit (w, x, y, z); ValueError if one is far
    from unit length."""
    q = np.asarray(q, dtype=float)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    for value in norm.ravel():
        if not 0.5 < value < 1.5:
            raise ValueError(f"orientation quaternion has norm {value:.3g}")
    return q[..., [3, 0, 1, 2]] / norm


def yaw_quaternion(yaw: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


def check_frame(frame_id: str, expected: str, what: str) -> None:
    if frame_id != expected:
        raise ValueError(f"{what} in frame {frame_id!r}, expected {expected!r}")


def base_state(msg: Odometry, com_offset: np.ndarray, frame_id: str) -> BaseState:
    """CoM = p_base + R c, v_CoM = v_base + omega x (R c), c the constant CoM offset in the base frame.

    The whole-body CoM moves with the legs; a constant offset (the CoM at q_ref) is our
    approximation until the estimator publishes the CoM, and the training environment plans
    with the same (geometry.rigid_offset_com). Velocities are odom-frame (contract).
    The numbers go into one array and are checked at once: every numpy call costs the
    control thread, several times more right after it slept than in a loop.
    """
    check_frame(msg.header.frame_id, frame_id, "odom")
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    values = np.array([p.x, p.y, p.z, o.x, o.y, o.z, o.w, v.x, v.y, v.z, w.x, w.y, w.z], dtype=float)
    _check_finite(values, ODOM_GROUPS)
    pos, vel, ang = values[:3], values[7:10], values[10:]
    contract.check_base_twist(vel, ang)
    wxyz = unit_wxyz(values[3:7])
    com, com_vel = rigid_offset_com(pos, wxyz, vel, ang, com_offset)
    return BaseState(com=com, com_vel=com_vel, yaw=float(geometry.yaw_of(wxyz)))


def feet_state(msg: PoseArray, frame_id: str) -> tuple[np.ndarray, np.ndarray]:
    """Sole positions (2, 3) m and yaws (2,) rad, [right, left], from the estimator's feet."""
    check_frame(msg.header.frame_id, frame_id, "feet")
    if len(msg.poses) != len(contract.FEET):
        raise ValueError(f"feet has {len(msg.poses)} poses, expected {len(contract.FEET)} [right, left]")
    values = np.array([[p.position.x, p.position.y, p.position.z,
                        p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w] for p in msg.poses],
                      dtype=float)
    _check_finite(values, FEET_GROUPS)
    return values[:, :3], geometry.yaw_of(unit_wxyz(values[:, 3:]))


# (what, columns) of the numbers base_state and feet_state read, in the order they are checked
ODOM_GROUPS = (("odom position", slice(0, 3)), ("odom orientation", slice(3, 7)),
               ("odom linear velocity", slice(7, 10)), ("odom angular velocity", slice(10, 13)))
FEET_GROUPS = (("feet position", slice(0, 3)), ("feet orientation", slice(3, 7)))


def _check_finite(values: np.ndarray, groups: tuple[tuple[str, slice], ...]) -> None:
    """ValueError naming the first group (columns of the last axis) with a non-finite number."""
    if np.isfinite(values).all():
        return
    for what, columns in groups:
        if not np.isfinite(values[..., columns]).all():
            raise ValueError(f"non-finite {what}")


def height_map(msg: Float32MultiArray) -> HeightMap:
    """The contract's height map message -> HeightMap (rows along y, columns along x)."""
    dims = msg.layout.dim
    if len(dims) != 2:
        raise ValueError(f"height map has {len(dims)} dimensions, expected 2 (y, x)")
    (axis_y, y0, res_y), (axis_x, x0, res_x) = (contract.decode_height_map_label(d.label) for d in dims)
    if (axis_y, axis_x) != ("y", "x"):
        raise ValueError(f"height map axes {(axis_y, axis_x)}, expected ('y', 'x')")
    if not math.isclose(res_x, res_y, rel_tol=1e-6):
        raise ValueError(f"height map resolutions differ: x {res_x}, y {res_y}")
    rows, cols, offset = dims[0].size, dims[1].size, msg.layout.data_offset
    data = np.asarray(msg.data, dtype=float)[offset:offset + rows * cols]
    return HeightMap.from_flat(data, rows, cols, x0, y0, res_x)


def pose(position: np.ndarray, yaw: float) -> Pose:
    return Pose(position=Point(x=float(position[0]), y=float(position[1]), z=float(position[2])),
                orientation=yaw_quaternion(float(yaw)))


FOOT_COLOURS = (ColorRGBA(r=0.9, g=0.2, b=0.2, a=1.0), ColorRGBA(r=0.2, g=0.4, b=0.9, a=1.0))  # right, left


def _marker(ns: str, ident: int, kind: int, colour: ColorRGBA) -> Marker:
    m = Marker(ns=ns, id=ident, type=kind, action=Marker.ADD, color=colour)
    m.lifetime.nanosec = 500_000_000  # markers vanish half a second after the planner stops
    return m


def markers(
    targets: np.ndarray, headings: np.ndarray, swing: int, final_icp: np.ndarray, icp_height: float,
    com: np.ndarray, command: np.ndarray,
) -> MarkerArray:
    """RViz markers: ns "steps" (ids 0 right, 1 left; the swing target opaque), ns "icp" (the
    predicted final ICP, eq. 7), ns "command" (arrow from the CoM's ground point along the
    command, 1 m per m/s). Headers are set by the caller."""
    out = []
    for k in range(len(contract.FEET)):
        colour = ColorRGBA(r=FOOT_COLOURS[k].r, g=FOOT_COLOURS[k].g, b=FOOT_COLOURS[k].b, a=1.0 if k == swing else 0.4)
        m = _marker("steps", k, Marker.CUBE, colour)
        m.pose = pose(targets[k], headings[k])
        m.scale.x, m.scale.y, m.scale.z = 0.15, 0.05, 0.02
        out.append(m)
    icp = _marker("icp", 0, Marker.SPHERE, ColorRGBA(r=1.0, g=0.85, b=0.1, a=1.0))
    icp.pose = pose(np.array([final_icp[0], final_icp[1], icp_height]), 0.0)
    icp.scale.x = icp.scale.y = icp.scale.z = 0.04
    out.append(icp)
    arrow = _marker("command", 0, Marker.ARROW, ColorRGBA(r=0.1, g=0.8, b=0.2, a=1.0))
    arrow.pose.orientation.w = 1.0
    base = Point(x=float(com[0]), y=float(com[1]), z=float(icp_height))
    arrow.points = [base, Point(x=base.x + float(command[0]), y=base.y + float(command[1]), z=base.z)]
    arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.02, 0.04, 0.06
    out.append(arrow)
    return MarkerArray(markers=out)
