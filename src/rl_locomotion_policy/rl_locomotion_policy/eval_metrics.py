"""Evaluation metrics: small pure functions on recorded traces.

Conventions: time t = 0 at the start of the episode (the gait clock's t' = 0), traces are
sampled at a fixed interval dt starting at t0, feet are indexed [right, left] as in the
planner. The gait schedule (lip_footstep_planner.gait): step n lasts [n T_s, (n+1) T_s);
even n = right stance / left swing, odd n = left stance / right swing. So the right foot
is scheduled to touch down at 2k T_s and lift off at (2k+1) T_s, the left foot to touch
down at (2k+1) T_s and lift off at 2k T_s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lip_footstep_planner import lip

RIGHT, LEFT = 0, 1


@dataclass(frozen=True)
class ContactEvents:
    """Transitions of one foot's contact trace, times in s."""

    touchdown: np.ndarray  # (k,) times of a no-contact -> contact transition
    liftoff: np.ndarray  # (m,) times of a contact -> no-contact transition


def contact_events(contact: np.ndarray, dt: float, t0: float = 0.0) -> ContactEvents:
    """Touchdown and lift-off times of a boolean contact trace.

    contact: (T,) bool, sample i taken at t0 + i dt. An event is stamped with the time of
    the first sample of the new state (so the resolution is dt). The first sample is no
    event (the state before it is unknown).
    """
    c = np.asarray(contact, dtype=bool)
    change = np.nonzero(c[1:] != c[:-1])[0] + 1
    times = t0 + change * dt
    return ContactEvents(touchdown=times[c[change]], liftoff=times[~c[change]])


def scheduled_phase_offset(foot: int, kind: str, step_duration: float) -> float:
    """The first scheduled time (s) of an event kind ("touchdown"/"liftoff") of a foot; the
    schedule repeats every 2 T_s."""
    if kind not in ("touchdown", "liftoff"):
        raise ValueError(f"kind {kind!r} not in ('touchdown', 'liftoff')")
    right_first = kind == "touchdown"  # right touches down at 0, lifts off at T_s
    return 0.0 if (foot == RIGHT) == right_first else step_duration


def schedule_errors(times: np.ndarray, first: float, period: float) -> np.ndarray:
    """|t - nearest (first + k period)| for each event time t (s); k any integer."""
    e = np.mod(np.asarray(times, dtype=float) - first, period)
    return np.minimum(e, period - e)


def contact_timing_errors(
    contact: np.ndarray, dt: float, step_duration: float, t_min: float = 0.0, t_max: float = np.inf,
    t0: float = 0.0,
) -> np.ndarray:
    """Contact timing errors (s) of both feet against the gait clock's step boundaries.

    contact: (T, 2) bool [right, left], sample i at t0 + i dt. Every touchdown and lift-off
    with t_min <= t < t_max is compared with the nearest scheduled event of the same foot
    and kind. Returns the errors (events of both feet, both kinds), unsorted.
    """
    out = []
    for foot in (RIGHT, LEFT):
        ev = contact_events(contact[:, foot], dt, t0)
        for kind, times in (("touchdown", ev.touchdown), ("liftoff", ev.liftoff)):
            times = times[(times >= t_min) & (times < t_max)]
            out.append(schedule_errors(times, scheduled_phase_offset(foot, kind, step_duration), 2 * step_duration))
    # the events lie on the dt grid, so anything below a nanosecond is the float noise of
    # i dt mod 2 T_s: without the rounding a gait exactly 20 ms late read 0.020000000000001 s
    # and failed a 0.02 s bound
    return np.round(np.concatenate(out), 9) if out else np.zeros(0)


def touchdown_count(contact: np.ndarray, dt: float, t_min: float = 0.0, t_max: float = np.inf) -> int:
    """Touchdowns of both feet with t_min <= t < t_max. contact: (T, 2) bool, sample i at i dt.

    A clean gait touches down once per step (T_s); a swing foot that brushes the ground
    (a scuff) adds a touchdown and a lift-off, both far from the schedule, which is how a
    scuffing gait fails the timing median while its steps are on time."""
    count = 0
    for foot in (RIGHT, LEFT):
        times = contact_events(contact[:, foot], dt).touchdown
        count += int(np.count_nonzero((times >= t_min) & (times < t_max)))
    return count


def swing_step_of_touchdown(time: float, foot: int, step_duration: float) -> int:
    """The step n in which `foot` swings whose scheduled end (n+1) T_s is nearest to a
    touchdown at `time` (s); the right foot swings in odd steps, the left in even ones.
    Returns -1 if that would be before step 0 (i.e. n < 0)."""
    parity = 1 if foot == RIGHT else 0
    # candidate end times (n+1) T_s with n = parity + 2k
    k = np.round((time / step_duration - 1 - parity) / 2.0)
    n = int(parity + 2 * k)
    return n if n >= 0 else -1


def touchdown_errors(
    contact: np.ndarray, feet_xy: np.ndarray, dt: float, targets_xy: np.ndarray, target_dt: float,
    step_duration: float, t_min: float = 0.0, t_max: float = np.inf,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Horizontal distance (m) between each foot at touchdown and its desired step.

    contact: (T, 2) bool and feet_xy: (T, 2, 2) m, sample i at i dt (physics rate).
    targets_xy: (S, 2, 2) m, the planner's desired steps [right, left], sample j describing
    the plan in force at time j target_dt (policy rate). A touchdown of foot f at t with
    t_min <= t < t_max is matched to the swing step n of f that is scheduled to end nearest
    to t (swing_step_of_touchdown), and compared with the target of f in the last plan of
    step n: the one the foot keeps as its stance target after the step (r_cs's), the same
    as any other of step n's plans when the planner plans at step starts, the newest when it
    re-plans every tick (the graph's planner node; the target in the middle of the step
    would charge a re-planned swing for where the target moved since).
    Returns (errors (k,), touchdown xy (k, 2), desired xy (k, 2)).
    """
    errors, actual, desired = [], [], []
    for foot in (RIGHT, LEFT):
        ev = contact_events(contact[:, foot], dt)
        for t in ev.touchdown[(ev.touchdown >= t_min) & (ev.touchdown < t_max)]:
            n = swing_step_of_touchdown(float(t), foot, step_duration)
            j = round((n + 1) * step_duration / target_dt) - 1  # the last policy tick of step n
            if n < 0 or j >= len(targets_xy):
                continue
            i = round(t / dt)
            actual.append(feet_xy[i, foot])
            desired.append(targets_xy[j, foot])
            errors.append(float(np.linalg.norm(feet_xy[i, foot] - targets_xy[j, foot])))
    if not errors:
        return np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2))
    return np.array(errors), np.array(actual), np.array(desired)


def windowed_velocity_errors(
    velocity: np.ndarray, command: np.ndarray, dt: float, window_s: float = 1.0, settle_s: float = 2.0,
    alive_s: float = np.inf,
) -> np.ndarray:
    """|mean velocity over a window - mean command over it| (planar norm, m/s) per window.

    velocity, command: (S, 2) m/s world frame, sample i at i dt. Windows are consecutive,
    non-overlapping, window_s long, the first starting at settle_s; only complete windows
    that end by alive_s (the time of a fall, inf when the episode survived) count.
    """
    per = round(window_s / dt)
    start = round(settle_s / dt)
    end = min(len(velocity), int(np.floor(alive_s / dt + 1e-9)) if np.isfinite(alive_s) else len(velocity))
    count = max(0, (end - start) // per)
    if count == 0:
        return np.zeros(0)
    v = velocity[start:start + count * per].reshape(count, per, 2).mean(1)
    c = command[start:start + count * per].reshape(count, per, 2).mean(1)
    return np.linalg.norm(v - c, axis=-1)


def wrap(angle: np.ndarray) -> np.ndarray:
    """Angle(s) wrapped to [-pi, pi), rad."""
    return np.mod(np.asarray(angle) + np.pi, 2.0 * np.pi) - np.pi


def heading_follow_time(
    yaw: np.ndarray, target: float, dt: float, t_change: float, tolerance: float = 0.3, hold_s: float = 1.0,
) -> float:
    """Seconds after t_change until the base yaw is within `tolerance` (rad) of `target`
    (rad) and stays there for hold_s (s); inf if it never does in the trace.

    yaw: (S,) rad, sample i at i dt. The hold must fit into the trace.
    """
    i0 = round(t_change / dt)
    hold = max(1, round(hold_s / dt))
    inside = np.abs(wrap(np.asarray(yaw)[i0:] - target)) <= tolerance
    if len(inside) < hold:
        return float("inf")
    # run[i] = all(inside[i:i + hold])
    csum = np.concatenate([[0], np.cumsum(~inside)])
    ok = (csum[hold:] - csum[:-hold]) == 0
    hits = np.nonzero(ok)[0]
    return float(hits[0] * dt) if len(hits) else float("inf")


def survival_share(fall_times: np.ndarray) -> float:
    """Share of episodes without a termination (fall time inf), in [0, 1]."""
    f = np.asarray(fall_times, dtype=float)
    return float(np.mean(~np.isfinite(f))) if len(f) else float("nan")


def median_or_nan(values: np.ndarray) -> float:
    """np.median, NaN for an empty array."""
    return float(np.median(values)) if len(values) else float("nan")


def step_start_capture_offsets(
    com_xy: np.ndarray, com_vel: np.ndarray, omega: np.ndarray, heading: np.ndarray, feet_xy: np.ndarray,
    dt_policy: float, dt_physics: float, step_duration: float, t_min: float = 0.0, t_max: float = np.inf,
) -> np.ndarray:
    """The capture point's offset from the support foot at the start of each step (m).

    The planner (eq. 7) multiplies xi_0 - p by e^(omega T_s) ~ 4, so this offset decides how
    far the swing target lands: on a LIP walking the commanded gait it equals the offsets
    (b_x, b_y) of eq. 9 (lip_fixed_point_offset); every centimetre it is off moves the
    target ~4 cm. com_xy, com_vel (S, 2) world, omega (S,) 1/s, heading (S,) rad: policy
    rate, sample j at j dt_policy. feet_xy (T, 2, 2) [right, left] at the physics rate.
    Step n starts at n T_s; its support foot is the right one for even n (gait schedule).
    Returns (k, 2): (along the heading, across towards the swing foot's side) for the steps
    starting in [t_min, t_max).
    """
    out = []
    n = int(np.ceil(t_min / step_duration - 1e-9))
    while n * step_duration < t_max:
        j, i = round(n * step_duration / dt_policy), round(n * step_duration / dt_physics)
        if j >= len(com_xy) or i >= len(feet_xy):
            break
        support = RIGHT if n % 2 == 0 else LEFT
        xi = com_xy[j] + com_vel[j] / omega[j]  # eq. 2
        d = xi - feet_xy[i, support]
        c, s = np.cos(heading[j]), np.sin(heading[j])
        toward_swing = 1.0 if support == RIGHT else -1.0  # the swing foot is on the left of a right support
        out.append((c * d[0] + s * d[1], toward_swing * (-s * d[0] + c * d[1])))
        n += 1
    return np.array(out) if out else np.zeros((0, 2))


def lip_fixed_point_offset(speed: float, width: float, omega: float, step_duration: float) -> np.ndarray:
    """(b_x, b_y) of eq. 9 at dT = T_s: the step-start capture offset of a LIP that walks the
    commanded gait periodically, since with xi_0 - p = b eq. 7 and 10 step
    (e^(omega T) - 1) b_x = s_d forward and (e^(omega T) + 1) b_y = w_d sideways."""
    b_x, b_y = lip.step_offsets(lip.step_length(speed, step_duration),
                                lip.step_width(width, step_duration, step_duration), omega, step_duration)
    return np.array([float(b_x), float(b_y)])
