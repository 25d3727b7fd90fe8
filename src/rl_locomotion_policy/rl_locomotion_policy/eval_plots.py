"""Figures of the evaluation, in the style of the paper's Fig. 4-6 (matplotlib, Agg, PNG)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from humanoid_common import contract
from rl_locomotion_policy import eval_metrics as m

if TYPE_CHECKING:
    from rl_locomotion_policy.evaluate import Thresholds, Trace

FOOT_NAMES = contract.FEET  # the order of every two-foot array
FOOT_COLORS = ("tab:red", "tab:blue")


def _runs(mask: np.ndarray, dt: float, t0: float = 0.0) -> list[tuple[float, float]]:
    """(start, length) in s of the True runs of a boolean trace sampled at t0 + i dt."""
    padded = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.nonzero(padded[1:] != padded[:-1])[0]
    return [(t0 + a * dt, (b - a) * dt) for a, b in zip(edges[::2], edges[1::2], strict=False)]


def _pick(traces: dict[str, Trace], preferred: tuple[str, ...]) -> Trace | None:
    for name in preferred:
        if name in traces:
            return traces[name]
    straight = [t for t in traces.values() if t.scenario.turn_command is None]
    return straight[0] if straight else next(iter(traces.values()), None)


def velocity_figure(traces: dict[str, Trace], th: Thresholds, path: Path) -> None:
    """Fig. 4 style: measured vs commanded velocity (time traces and command sweep)."""
    fig, (ax_t, ax_c) = plt.subplots(1, 2, figsize=(11, 4))
    commands, means, stds = [], [], []
    for name, tr in traces.items():
        if tr.scenario.turn_command is not None:
            continue
        cmd = np.asarray(tr.scenario.command)
        speed = float(np.linalg.norm(cmd))
        direction = cmd / speed if speed > 0 else np.array([1.0, 0.0])
        alive_n = tr.base_vel.shape[1] if not np.isfinite(tr.fall_s[0]) else round(tr.fall_s[0] / tr.dt_policy)
        t = np.arange(alive_n) * tr.dt_policy
        along = tr.base_vel[0, :alive_n] @ direction
        win = max(1, min(round(th.window_s / tr.dt_policy), len(along)))
        smooth = np.convolve(along, np.ones(win) / win, mode="same")
        (line,) = ax_t.plot(t, smooth, lw=1.2, label=f"{name} (1 s avg)")
        ax_t.axhline(speed, color=line.get_color(), ls="--", lw=0.8)
        alive = ~np.isfinite(tr.fall_s)
        start = round(th.settle_s / tr.dt_policy)
        if alive.any() and start < tr.base_vel.shape[1]:
            v = tr.base_vel[alive, start:] @ direction
            commands.append(speed)
            means.append(float(v.mean()))
            stds.append(float(v.std()))
            ax_c.annotate(name, (speed, float(v.mean())), fontsize=6, xytext=(3, 3), textcoords="offset points")
    ax_t.set(xlabel="time (s)", ylabel="base velocity along command (m/s)",
             title="episode 0 until its end or fall (dashed: command)")
    ax_t.legend(fontsize=6)
    if commands:
        ax_c.errorbar(commands, means, yerr=stds, fmt="o", capsize=3, label="measured (surviving episodes)")
        top = max(commands) + 0.25
        ax_c.plot([0, top], [0, top], "k--", lw=0.8, label="command")
    ax_c.set(xlabel="commanded speed (m/s)", ylabel="measured speed along command (m/s)",
             title=f"after {th.settle_s:g} s settling, mean +/- std")
    if commands:
        ax_c.legend(fontsize=7)
    else:
        ax_c.text(0.5, 0.5, "no surviving episode", ha="center", transform=ax_c.transAxes)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def contact_figure(tr: Trace, th: Thresholds, path: Path, span_s: float = 3.0) -> None:
    """Fig. 5 style: desired (gait clock) vs measured contact of each foot, episode 0."""
    end = float(min(tr.fall_s[0], tr.duration_s))  # nothing after a fall
    t0 = min(th.settle_s, max(0.0, end - span_s))
    t1 = min(end, t0 + span_s)
    i0, i1 = round(t0 / tr.dt_physics), round(t1 / tr.dt_physics)
    t = np.arange(i0, i1) * tr.dt_physics
    fig, ax = plt.subplots(figsize=(10, 2.8))
    for foot in (m.RIGHT, m.LEFT):
        n = np.floor(t / tr.step_duration + 1e-9).astype(int)
        desired = (n % 2 == 0) if foot == m.RIGHT else (n % 2 == 1)
        y = 2.0 * (1 - foot)
        ax.broken_barh(_runs(desired, tr.dt_physics, t[0] if len(t) else 0.0), (y + 0.5, 0.4),
                       facecolors="0.75", label="desired" if foot == 0 else None)
        ax.broken_barh(_runs(tr.contact[0, i0:i1, foot], tr.dt_physics, t[0] if len(t) else 0.0), (y + 0.05, 0.4),
                       facecolors=FOOT_COLORS[foot], label=f"measured {FOOT_NAMES[foot]}")
    ax.set_yticks([0.5, 2.5], ["left", "right"])
    ax.set(xlabel="time (s)", xlim=(t0, t1),
           title=f"{tr.scenario.name}, episode 0: contact schedule (T_s = {tr.step_duration:g} s)")
    ax.legend(fontsize=7, loc="upper right", ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def footstep_figure(tr: Trace, th: Thresholds, path: Path, span_s: float = 4.0) -> None:
    """Fig. 6 style: desired vs actual footsteps, foot trajectories and the CoM path (top view)."""
    end = float(min(tr.fall_s[0], tr.duration_s))
    t0 = min(th.settle_s, max(0.0, end - span_s))
    t1 = min(end, t0 + span_s)
    fig, ax = plt.subplots(figsize=(8, 5))
    i0, i1 = round(t0 / tr.dt_physics), round(t1 / tr.dt_physics)
    j0, j1 = round(t0 / tr.dt_policy), round(t1 / tr.dt_policy) + 1
    _, actual, desired = m.touchdown_errors(tr.contact[0], tr.feet_xy[0], tr.dt_physics, tr.targets_xy[0],
                                            tr.dt_policy, tr.step_duration, t0, t1)
    for foot in (m.RIGHT, m.LEFT):
        xy = tr.feet_xy[0, i0:i1, foot]
        ax.plot(xy[:, 0], xy[:, 1], color=FOOT_COLORS[foot], lw=0.8, label=f"{FOOT_NAMES[foot]} foot")
    ax.plot(tr.com_xy[0, j0:j1, 0], tr.com_xy[0, j0:j1, 1], "k-", lw=1.5, label="CoM (as the planner reads it)")
    if len(actual):
        ax.plot(desired[:, 0], desired[:, 1], "gx", ms=9, mew=2, label="desired step")
        ax.plot(actual[:, 0], actual[:, 1], "o", mfc="none", mec="m", ms=8, label="touchdown")
        for a, d in zip(actual, desired, strict=False):
            ax.plot([a[0], d[0]], [a[1], d[1]], "m:", lw=0.8)
    ax.set(xlabel="x (m)", ylabel="y (m)", aspect="equal",
           title=f"{tr.scenario.name}, episode 0, t = {t0:.1f}-{t1:.1f} s")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def heading_figure(traces: dict[str, Trace], th: Thresholds, path: Path) -> None:
    """Base yaw after the change of command direction (turn scenarios, all episodes)."""
    turns = [t for t in traces.values() if t.scenario.turn_command is not None]
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for tr in turns:
        target = float(np.arctan2(tr.scenario.turn_command[1], tr.scenario.turn_command[0]))
        t = np.arange(tr.yaw.shape[1]) * tr.dt_policy
        err = m.wrap(tr.yaw - target)
        for ep in range(err.shape[0]):
            n = len(t) if not np.isfinite(tr.fall_s[ep]) else round(tr.fall_s[ep] / tr.dt_policy)  # until a fall
            ax.plot(t[:n], err[ep, :n], lw=0.6, alpha=0.6, label=tr.scenario.name if ep == 0 else None)
        ax.axvline(tr.turn_s or 0.0, color="k", lw=0.6)
        ax.axvline((tr.turn_s or 0.0) + th.heading_follow_s, color="k", ls=":", lw=0.6)
    ax.axhspan(-th.heading_tolerance, th.heading_tolerance, color="g", alpha=0.15, label="tolerance")
    ax.set(xlabel="time (s)", ylabel="yaw - commanded heading (rad)",
           title="heading vs the new command (each episode until its end or fall)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_figures(traces: dict[str, Trace], metrics: dict, out: Path, th: Thresholds) -> list[Path]:
    """velocity_tracking.png, contact_schedule.png, footsteps.png (+ heading.png with turns)."""
    paths: list[Path] = []
    if any(t.scenario.turn_command is None for t in traces.values()):
        velocity_figure(traces, th, out / "velocity_tracking.png")
        paths.append(out / "velocity_tracking.png")
    tr = _pick(traces, ("forward_0.5", "forward_1.0"))
    if tr is not None:
        contact_figure(tr, th, out / "contact_schedule.png")
        footstep_figure(tr, th, out / "footsteps.png")
        paths += [out / "contact_schedule.png", out / "footsteps.png"]
    if any(t.scenario.turn_command is not None for t in traces.values()):
        heading_figure(traces, th, out / "heading.png")
        paths.append(out / "heading.png")
    return paths
