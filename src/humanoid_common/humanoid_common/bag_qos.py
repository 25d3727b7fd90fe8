"""QoS between the live graph (rclpy) and bag metadata (rosbags), the way rosbag2 adapts it.

Recording subscribes with a profile every offered publisher is compatible with and stores
the publishers' offered profiles in the bag (offered_qos_profiles), so a replay can offer
the same. Both enums use the rmw numbering, so values convert by name.
"""

from __future__ import annotations

from collections.abc import Sequence

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

# rosbag2 (Jazzy) writes an infinite duration as the largest int64 nanoseconds, split.
INFINITE_NS = 2**63 - 1
# rmw reports "infinite" deadlines/lifespans in various encodings; treat anything this long as it.
_INFINITE_THRESHOLD_NS = 2**31 * 1_000_000_000

# Recording and replay keep this many messages per topic so a burst is not dropped.
RECORD_DEPTH = 100


def _time(duration: Duration) -> QosTime:
    ns = duration.nanoseconds
    if ns <= 0 or ns >= _INFINITE_THRESHOLD_NS:
        # 0 is rmw's "default" (= infinite for deadline, lifespan and lease).
        ns = INFINITE_NS if ns else 0
    sec, nsec = divmod(ns, 1_000_000_000)
    return QosTime(sec, nsec)


def to_bag_qos(profile: QoSProfile) -> Qos:
    """A live (offered) QoS profile as rosbags stores it in metadata."""
    return Qos(
        history=QosHistory[profile.history.name],
        depth=int(profile.depth),
        reliability=QosReliability[profile.reliability.name],
        durability=QosDurability[profile.durability.name],
        deadline=_time(profile.deadline),
        lifespan=_time(profile.lifespan),
        liveliness=QosLiveliness[profile.liveliness.name],
        liveliness_lease_duration=_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def _adapted(reliable: bool, transient_local: bool, depth: int) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient_local else DurabilityPolicy.VOLATILE,
        liveliness=LivelinessPolicy.AUTOMATIC,
    )


def subscription_qos(offered: Sequence[QoSProfile]) -> QoSProfile:
    """A recording profile matching every offered one (rosbag2's adaptive QoS).

    Reliable only if all publishers are reliable (a reliable reader does not match a
    best-effort writer); transient local only if all are (to get latched samples).
    """
    reliable = bool(offered) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return _adapted(reliable, latched, RECORD_DEPTH)


def replay_qos(recorded: Sequence[Qos]) -> QoSProfile:
    """The profile a replay offers for a topic, from the recorded offered profiles.

    A best-effort recording replays best effort (reliable would not add anything the
    original subscribers expected); durability likewise. Without metadata: reliable, volatile.
    """
    if not recorded:
        return _adapted(True, False, RECORD_DEPTH)
    reliable = all(q.reliability == QosReliability.RELIABLE for q in recorded)
    latched = all(q.durability == QosDurability.TRANSIENT_LOCAL for q in recorded)
    depth = max([RECORD_DEPTH, *(q.depth for q in recorded)])
    return _adapted(reliable, latched, depth)
