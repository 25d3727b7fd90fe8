"""The walk demo's report: report.md and PNG plots from a Recording (no ROS needed).

Plots (matplotlib, Agg backend: no display):
  velocity.png  commanded vs measured (ground truth and estimator) base velocity, x and y
  steps.png     desired step targets (the swing foot's target at the end of each step) vs
                ground-truth touchdowns, with the base path, top view
  contacts.png  the planner's contact schedule vs the simulator's contact forces
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from humanoid_common import contract
from humanoid_common.bag_gaps import missing_of, recorded_gap_lines
from humanoid_common.demo_monitor import Recording

CONTACT_FORCE = 20.0  # N: a foot carrying more than this is on the ground (robot weight ~ 250 N)


def _array(rows: list[tuple[float, ...]], width: int) -> np.ndarray:
    return np.array(rows, dtype=float).reshape(-1, width)


def touchdowns(contacts: np.ndarray, feet: np.ndarray) -> list[tuple[int, float, float, float]]:
    """(foot 0 right / 1 left, t, x, y) where a foot's contact force rises past CONTACT_FORCE."""
    out = []
    if len(contacts) < 2 or len(feet) == 0:
        return out
    for k in range(2):
        on = contacts[:, 1 + k] > CONTACT_FORCE
        for i in np.flatnonzero(on[1:] & ~on[:-1]) + 1:
            j = min(int(np.searchsorted(feet[:, 0], contacts[i, 0])), len(feet) - 1)
            out.append((k, float(contacts[i, 0]), float(feet[j, 1 + 2 * k]), float(feet[j, 2 + 2 * k])))
    return out


def step_targets(gait: np.ndarray, steps: np.ndarray) -> list[tuple[int, float, float, float]]:
    """(swing foot, t, x, y): the swing foot's desired step in the last sample of each step."""
    out = []
    if len(gait) < 2 or len(steps) == 0:
        return out
    ends = np.flatnonzero(np.diff(gait[:, 4]) != 0)  # last sample before the step index changes
    for i in ends:
        foot = int(gait[i, 3])
        j = min(int(np.searchsorted(steps[:, 0], gait[i, 0], side="right")) - 1, len(steps) - 1)
        if j >= 0:
            out.append((foot, float(gait[i, 0]), float(steps[j, 1 + 2 * foot]), float(steps[j, 2 + 2 * foot])))
    return out


def metrics(rec: Recording, t0: float) -> dict[str, float]:
    """Distances, speeds and estimator errors after t0 (sim s)."""
    gt, est, cmd = _array(rec.ground_truth, 8), _array(rec.estimate, 6), _array(rec.command, 3)
    out: dict[str, float] = {}
    gt = gt[gt[:, 0] >= t0]
    if len(gt) > 1:
        out["sim_time_driven"] = float(gt[-1, 0] - gt[0, 0])
        out["distance_walked"] = float(np.linalg.norm(gt[-1, 1:3] - gt[0, 1:3]))
    if len(cmd) > 1:
        dt = np.diff(cmd[:, 0])
        out["distance_commanded"] = float(np.linalg.norm((cmd[:-1, 1:3] * dt[:, None]).sum(axis=0)))
    if len(gt) and len(est):
        e, g = paired_by_stamp(est, gt)
        if len(e):
            out.update(estimator_errors(e, g))
    return out


def paired_by_stamp(est: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows of the estimate and of ground truth with the same stamp (both sim time, column 0)."""
    index = {round(t, 4): i for i, t in enumerate(gt[:, 0])}
    pairs = [(i, index[round(t, 4)]) for i, t in enumerate(est[:, 0]) if round(t, 4) in index]
    return est[[p[0] for p in pairs]], gt[[p[1] for p in pairs]]


def estimator_errors(e: np.ndarray, g: np.ndarray) -> dict[str, float]:
    """Estimator against ground truth on paired rows [t, x, y, z, vx, vy, ...].

    Height and planar velocity RMS; drift = how far the estimated xy displacement since the
    first pair ends from the true one (x, y are unobservable: they drift), and that per
    metre the robot walked (only when it walked at least 0.5 m: per metre of a few
    centimetres says nothing).
    """
    out = {
        "estimator_height_rms": float(np.sqrt(np.mean((e[:, 3] - g[:, 3]) ** 2))),
        "estimator_velocity_rms": float(np.sqrt(np.mean(np.sum((e[:, 4:6] - g[:, 4:6]) ** 2, axis=1)))),
    }
    drift = float(np.linalg.norm((e[-1, 1:3] - e[0, 1:3]) - (g[-1, 1:3] - g[0, 1:3])))
    walked = float(np.sum(np.linalg.norm(np.diff(g[:, 1:3], axis=0), axis=1)))
    out["estimator_xy_drift"] = drift
    if walked >= 0.5:
        out["estimator_drift_per_m"] = drift / walked
    return out


def _since(rows: list[tuple[float, ...]], width: int, t0: float) -> np.ndarray:
    """Rows from t0 on (the harness phase before the script is left out of the plots)."""
    a = _array(rows, width)
    return a[a[:, 0] >= t0]


def _plots(out: Path, rec: Recording, t0: float) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gt, est, cmd = _since(rec.ground_truth, 8, t0), _since(rec.estimate, 6, t0), _since(rec.command, 3, t0)
    gait, steps = _since(rec.gait, 7, t0), _since(rec.steps, 5, t0)
    contacts, feet = _since(rec.contacts, 3, t0), _since(rec.feet, 5, t0)
    files = []

    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for k, axis in enumerate("xy"):
        ax = axes[k]
        ax.plot(cmd[:, 0] - t0, cmd[:, 1 + k], "k--", label="commanded")
        _truth_and_estimate(ax, gt, est, 4 + k, t0)
        ax.set_ylabel(f"v{axis} (m/s)")
        ax.grid(True)
    axes[0].legend(loc="upper left")
    axes[1].set_xlabel("sim time since the script started (s)")
    files.append(_save(fig, out / "velocity.png"))

    fig, ax = plt.subplots(figsize=(7, 7))
    ax.plot(gt[:, 1], gt[:, 2], "k-", lw=1, label="base (ground truth)")
    for foot, marker, name in ((0, "o", "right"), (1, "s", "left")):
        desired = [(x, y) for f, _, x, y in step_targets(gait, steps) if f == foot]
        actual = [(x, y) for f, _, x, y in touchdowns(contacts, feet) if f == foot]
        if desired:
            ax.plot(*np.array(desired).T, marker, mfc="none", label=f"desired {name}")
        if actual:
            ax.plot(*np.array(actual).T, marker, ms=4, label=f"touchdown {name}")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True)
    ax.legend()
    files.append(_save(fig, out / "steps.png"))

    fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    for k, name in enumerate(contract.FEET):
        ax = axes[k]
        if len(gait):
            ax.step(gait[:, 0] - t0, gait[:, 5 + k], where="post", label="scheduled stance")
        if len(contacts):
            ax.plot(contacts[:, 0] - t0, (contacts[:, 1 + k] > CONTACT_FORCE).astype(float) * 0.9, ".", ms=2,
                    label=f"contact > {CONTACT_FORCE:.0f} N (ground truth)")
        ax.set_ylabel(name)
        ax.set_ylim(-0.1, 1.1)
    axes[0].legend(loc="upper right")
    axes[1].set_xlabel("sim time since the script started (s)")
    files.append(_save(fig, out / "contacts.png"))

    if len(est):
        e, g = paired_by_stamp(est, gt)
        fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
        for k, name in enumerate("xyz"):
            _truth_and_estimate(axes[k], g, e, 1 + k, t0)
            axes[k].set_ylabel(f"base {name} (m)")
            axes[k].grid(True)
        axes[0].legend(loc="upper left")
        axes[2].set_xlabel("sim time since the script started (s)")
        files.append(_save(fig, out / "estimator.png"))
    return files


def _truth_and_estimate(ax: object, gt: np.ndarray, est: np.ndarray, column: int, t0: float) -> None:
    """Ground truth and the estimate of one column against time since the script started."""
    ax.plot(gt[:, 0] - t0, gt[:, column], label="ground truth")  # type: ignore[attr-defined]
    ax.plot(est[:, 0] - t0, est[:, column], alpha=0.7, label="estimator")  # type: ignore[attr-defined]


def _save(fig: object, path: Path) -> str:
    fig.tight_layout()  # type: ignore[attr-defined]
    fig.savefig(path, dpi=90)  # type: ignore[attr-defined]
    import matplotlib.pyplot as plt

    plt.close(fig)  # type: ignore[arg-type]
    return path.name


def render_video(out: Path) -> str | None:
    """video.gif from the simulator's recording (qpos.npz), or None if that fails."""
    qpos, video = out / "qpos.npz", out / "video.gif"
    if not qpos.is_file():
        return None
    cmd = [sys.executable, "-m", "mujoco_sim_bridge.render", "--qpos", str(qpos), "--out", str(video)]
    result = subprocess.run(cmd,
                            capture_output=True, text=True, timeout=600)
    return video.name if result.returncode == 0 and video.exists() else None


def gap_report(bag: Path) -> list[str]:
    """The recording's gaps by the messages' stamps (bag_record's count in metadata.yaml):
    the topics that lost messages, or that none did."""
    metadata = bag / "metadata.yaml"
    if not metadata.is_file():
        return ["The bag was not finalised (no metadata.yaml): gaps unknown."]
    gap_lines = recorded_gap_lines(metadata.read_text(encoding="utf-8"))
    if not gap_lines:
        return ["bag_record counted no stamped topics."]
    lossy = [line for line in gap_lines if missing_of(line) > 0]
    if not lossy:
        return [f"None: every message of the {len(gap_lines)} stamped topics is in the bag, by their stamps."]
    return [f"- {line}" for line in lossy]


def write_report(out: Path, rec: Recording, summary: str, code: int, t0: float, segments: list[str],
                 video: str | None = None) -> Path:
    """report.md (and the plots) in out; returns the report's path."""
    t0 = t0 if np.isfinite(t0) else (rec.ground_truth[0][0] if rec.ground_truth else 0.0)
    figures = _plots(out, rec, t0) if rec.ground_truth else []
    m = metrics(rec, t0)
    lines = [
        "# Walk demo report", "",
        f"**Result: {'OK' if code == 0 else 'FAILED'}** (exit status {code}): {summary}", "",
        f"Script: {', '.join(segments)}.", "",
        "| quantity | value |", "|---|---|",
        *(f"| {k.replace('_', ' ')} | {v:.3f} |" for k, v in m.items()),
        f"| joint_targets received | {rec.targets} |", "",
        "Distances in m (straight line start to end of the driven part), times in s of simulated",
        "time, estimator errors against ground truth (height in m, velocity in m/s, xy drift in m",
        "and per metre walked).", "",
    ]
    lines += [f"![{name}]({name})" for name in figures]
    if video:
        lines += ["", f"Video: [{video}]({video})"]
    lines += ["", "## Safety and state events (diagnostics)", ""]
    lines += [f"- t={t - t0:+.2f} s `{node}`: {message}" for t, node, message in rec.events[-40:]]
    if (out / "bag").exists():
        lines += ["", "The rosbag (MCAP) of every topic is in `bag/`; see docs/rosbags.md to replay it."]
        lines += ["", "## Recording gaps", "", *gap_report(out / "bag")]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
