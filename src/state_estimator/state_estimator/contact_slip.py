"""How still is the point the filter assumes still? A recorded walk against ground truth.

    python -m state_estimator.contact_slip BAG [--settle 2.0] [--json OUT]

The filter's leg-odometry measurement is v_base = -(velocity of the stance foot's contact
point relative to the base): it holds only if that point does not move in the world. For
every joint_states sample of a bag recorded in simulation (walk_demo writes one), this
computes the world velocity of each contact-point model of kinematics.py ("sole", the
mid-foot; "rolling", the toe/heel blend) from the simulator's ground truth:

    v_point = v_base_true + w_true x (R p_b) + R J(q) qd

and averages it over the samples where the gait schedule gives a foot full trust (the
samples the filter leans on). Its component along the direction of travel, over the base
speed, is the share of the distance the estimate must lose (a point sliding forward by
1 cm per 10 cm walked makes the estimate read 10 % short). The estimator's own odom in the
bag, if any, is compared with the truth the same way.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from humanoid_common.bag_io import BagError, open_reader, read_messages
from humanoid_common.contract import decode_gait_phase
from humanoid_common.geometry import quat_to_matrix
from humanoid_common.parameter_file import read_parameter_file
from humanoid_common.paths import config_file
from humanoid_common.robot import load_robot_config
from humanoid_common.wire import stamp_to_sec
from state_estimator.kinematics import CONTACT_POINTS, LegKinematics
from state_estimator.trust import schedule_trust

FULL_TRUST = 0.99


def gait_settings() -> tuple[float, float, float]:
    """(gait_phase_timeout, gait_phase_max_extrapolation, trust_window) of config/state_estimator.yaml,
    so the samples checked are the ones the node trusts."""
    params = read_parameter_file(config_file("state_estimator.yaml"), "state_estimator")
    return (float(params["gait_phase_timeout"]), float(params["gait_phase_max_extrapolation"]),
            float(params["trust_window"]))


@dataclass(frozen=True)
class Streams:
    """A bag's streams as arrays, stamps in s (message header stamps)."""

    joint_t: np.ndarray  # (J,)
    q: np.ndarray  # (J, 10) robot joint order
    qd: np.ndarray  # (J, 10)
    truth_t: np.ndarray  # (G,)
    truth_pos: np.ndarray  # (G, 3) world
    truth_quat: np.ndarray  # (G, 4) w, x, y, z
    truth_vel: np.ndarray  # (G, 3) world
    truth_angvel: np.ndarray  # (G, 3) world
    gait: list[dict[str, float]]  # decoded gait_phase messages, in stamp order
    odom_t: np.ndarray  # (O,) the estimator's odom, may be empty
    odom_pos: np.ndarray  # (O, 3)


def read_streams(bag: Path, joint_names: tuple[str, ...]) -> Streams:
    """joint_states, ground_truth/odom, gait_phase and odom of a bag; BagError if one of the
    first three is missing."""
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    joints, truth, gait, odom = [], [], [], []
    reader = open_reader(bag)
    try:
        for topic, _, data in read_messages(reader, ["/joint_states", "/ground_truth/odom", "/gait_phase", "/odom"]):
            if topic == "/joint_states":
                m = deserialize_message(data, JointState)
                index = [list(m.name).index(n) for n in joint_names]
                t = stamp_to_sec(m.header.stamp)
                joints.append((t, [m.position[i] for i in index], [m.velocity[i] for i in index]))
            elif topic == "/gait_phase":
                gait.append(decode_gait_phase(list(deserialize_message(data, Float64MultiArray).data)))
            else:
                m = deserialize_message(data, Odometry)
                p, o = m.pose.pose.position, m.pose.pose.orientation
                v, w = m.twist.twist.linear, m.twist.twist.angular
                t = stamp_to_sec(m.header.stamp)
                row = (t, [p.x, p.y, p.z], [o.w, o.x, o.y, o.z], [v.x, v.y, v.z], [w.x, w.y, w.z])
                (truth if topic == "/ground_truth/odom" else odom).append(row)
    finally:
        reader.close()
    for name, rows in (("joint_states", joints), ("ground_truth/odom", truth), ("gait_phase", gait)):
        if not rows:
            raise BagError(f"{bag}: no {name} messages (record a simulated walk, e.g. walk_demo's bag)")
    joints.sort(key=lambda r: r[0])
    truth.sort(key=lambda r: r[0])
    gait.sort(key=lambda g: g["stamp"])
    odom.sort(key=lambda r: r[0])
    return Streams(
        joint_t=np.array([r[0] for r in joints]), q=np.array([r[1] for r in joints]),
        qd=np.array([r[2] for r in joints]), truth_t=np.array([r[0] for r in truth]),
        truth_pos=np.array([r[1] for r in truth]), truth_quat=np.array([r[2] for r in truth]),
        truth_vel=np.array([r[3] for r in truth]), truth_angvel=np.array([r[4] for r in truth]),
        gait=gait, odom_t=np.array([r[0] for r in odom]), odom_pos=np.array([r[1] for r in odom]).reshape(-1, 3),
    )


def _latest_gait(gait: list[dict[str, float]], stamps: np.ndarray) -> np.ndarray:
    """Index of the newest gait message at or before each stamp (-1 if none)."""
    gait_t = np.array([g["stamp"] for g in gait])
    return np.searchsorted(gait_t, stamps, side="right") - 1


def slip_of(streams: Streams, contact_point: str, settle: float, step_duration: float) -> dict[str, float]:
    """For one contact-point model: the mean world velocity of the fully trusted contact
    points, along and across the mean direction of travel, and as a share of the base speed."""
    robot = load_robot_config()
    kin = LegKinematics(robot.model_path, robot.joint_names, contact_point)
    t0 = streams.joint_t[0] + settle
    rows = np.flatnonzero((streams.joint_t >= max(t0, streams.truth_t[0])) & (streams.joint_t <= streams.truth_t[-1]))
    gait_index = _latest_gait(streams.gait, streams.joint_t[rows])
    timeout, max_extrapolation, window = gait_settings()
    point_v, base_v = [], []
    for row, g in zip(rows, gait_index, strict=True):
        t = streams.joint_t[row]
        trust = None if g < 0 else schedule_trust(streams.gait[g], t, timeout, max_extrapolation, window, step_duration)
        if trust is None or not (trust >= FULL_TRUST).any():
            continue
        k = min(int(np.searchsorted(streams.truth_t, t)), len(streams.truth_t) - 1)
        v = np.array([np.interp(t, streams.truth_t, streams.truth_vel[:, i]) for i in range(3)])
        w = np.array([np.interp(t, streams.truth_t, streams.truth_angvel[:, i]) for i in range(3)])
        rotation = quat_to_matrix(streams.truth_quat[k])
        # FeetKinematics.velocity = w x R p_b + R J qd (relative to the base, world axes)
        velocity = v + kin.feet(streams.q[row], streams.qd[row], rotation, rotation.T @ w).velocity
        for foot in np.flatnonzero(trust >= FULL_TRUST):
            point_v.append(velocity[foot, :2])
            base_v.append(v[:2])
    if not point_v:
        raise BagError("no fully trusted stance samples after the settling time")
    point, base = np.mean(point_v, axis=0), np.mean(base_v, axis=0)
    travel = base / max(float(np.linalg.norm(base)), 1e-9)
    along = float(point @ travel)
    return {"samples": len(point_v), "base_speed": float(np.linalg.norm(base)), "point_velocity_along": along,
            "point_velocity_across": float(point @ np.array([-travel[1], travel[0]])),
            "point_speed_rms": float(np.sqrt(np.mean(np.sum(np.square(point_v), axis=1)))),
            "distance_share_lost": along / max(float(np.linalg.norm(base)), 1e-9)}


def estimate_shortfall(streams: Streams, settle: float) -> float | None:
    """1 - (estimated distance / true distance) over the bag after settling, None without odom."""
    if streams.odom_t.size < 2:
        return None
    t0, t1 = max(streams.odom_t[0], streams.truth_t[0]) + settle, min(streams.odom_t[-1], streams.truth_t[-1])

    def travelled(t: np.ndarray, pos: np.ndarray) -> float:
        a = np.array([np.interp(t0, t, pos[:, i]) for i in range(2)])
        b = np.array([np.interp(t1, t, pos[:, i]) for i in range(2)])
        return float(np.linalg.norm(b - a))

    true = travelled(streams.truth_t, streams.truth_pos)
    return None if true < 0.1 else 1.0 - travelled(streams.odom_t, streams.odom_pos) / true


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bag", type=Path)
    p.add_argument("--settle", type=float, default=2.0, help="s skipped at the start (standing, release)")
    p.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = p.parse_args(argv)
    robot = load_robot_config()
    try:
        streams = read_streams(args.bag, robot.joint_names)
        result: dict[str, object] = {m: slip_of(streams, m, args.settle, robot.step_duration) for m in CONTACT_POINTS}
    except (BagError, ValueError) as err:
        print(f"contact_slip: {err}", file=sys.stderr)
        return 2
    result["estimate_distance_shortfall"] = estimate_shortfall(streams, args.settle)
    for model in CONTACT_POINTS:
        r = result[model]
        print(f"{model:8s}: {r['samples']} trusted stance samples, base speed {r['base_speed']:.3f} m/s, "
              f"contact point moves {r['point_velocity_along']:+.3f} m/s along travel "
              f"({100 * r['distance_share_lost']:+.1f} % of the distance), {r['point_velocity_across']:+.3f} across, "
              f"rms speed {r['point_speed_rms']:.3f}")
    shortfall = result["estimate_distance_shortfall"]
    if shortfall is not None:
        print(f"estimator odom in the bag covers {100 * (1 - shortfall):.1f} % of the true distance")
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
