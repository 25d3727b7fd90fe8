"""The training record's figures: curves from a run's TensorBoard events, and speed shares.

    python -m rl_locomotion_policy.train_report RUN_DIR [--out DIR]

Writes curves.png (episode length, mean reward, reward terms, noise std vs iteration) and
curves.csv, and prints the PPO update's share of wall time and the collection speed.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

PANELS = (
    ("Train/mean_episode_length", "mean episode length (policy steps)"),
    ("Train/mean_reward", "mean reward per episode"),
    ("Policy/mean_std", "action noise std (rad)"),
    ("Perf/total_fps", "env steps / s"),
)


def read_scalars(run_dir: Path) -> dict[str, list[tuple[int, float]]]:
    """All scalar series of the run's event files, {tag: [(step, value)]} sorted by step."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    files = sorted(run_dir.glob("events.out.tfevents.*"))
    if not files:
        raise FileNotFoundError(f"no TensorBoard event file in {run_dir}")
    series: dict[str, dict[int, float]] = {}
    for path in files:
        acc = EventAccumulator(str(path), size_guidance={"scalars": 0})
        acc.Reload()
        for tag in acc.Tags()["scalars"]:
            series.setdefault(tag, {}).update({e.step: e.value for e in acc.Scalars(tag)})
    return {tag: sorted(values.items()) for tag, values in series.items()}


def update_share(scalars: dict[str, list[tuple[int, float]]]) -> float:
    """PPO update time / (collection + update) time over the whole run."""
    learn = sum(v for _, v in scalars.get("Perf/learning_time", []))
    collect = sum(v for _, v in scalars.get("Perf/collection_time", []))
    return learn / max(learn + collect, 1e-9)


def plot_curves(scalars: dict[str, list[tuple[int, float]]], path: Path) -> Path:
    terms = sorted(t for t in scalars if t.startswith("Episode_Reward/"))
    fig, axes = plt.subplots(2, 3, figsize=(15, 7))
    for ax, (tag, label) in zip(axes.flat[:4], PANELS, strict=True):
        if tag in scalars:
            steps, values = zip(*scalars[tag], strict=True)
            ax.plot(steps, values, lw=1)
        ax.set(title=label, xlabel="iteration")
        ax.grid(alpha=0.3)
    for ax, sign in zip(axes.flat[4:], (1, -1), strict=True):
        for tag in terms:
            steps, values = zip(*scalars[tag], strict=True)
            if sign * sum(values) > 0:
                ax.plot(steps, values, lw=1, label=tag.split("/", 1)[1])
        ax.set(title="reward terms per second of episode" + (" (positive)" if sign > 0 else " (penalties)"),
               xlabel="iteration")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def write_csv(scalars: dict[str, list[tuple[int, float]]], path: Path) -> Path:
    tags = sorted(scalars)
    steps = sorted({s for series in scalars.values() for s, _ in series})
    lookup = {tag: dict(series) for tag, series in scalars.items()}
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(["iteration", *tags])
        for step in steps:
            writer.writerow([step, *(lookup[t].get(step, "") for t in tags)])
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--out", type=Path, default=None, help="default: the run directory")
    args = parser.parse_args(argv)
    out = args.out or args.run_dir
    out.mkdir(parents=True, exist_ok=True)
    try:
        scalars = read_scalars(args.run_dir)
    except FileNotFoundError as err:
        print(f"train_report: {err}", file=sys.stderr)
        return 2
    plot_curves(scalars, out / "curves.png")
    write_csv(scalars, out / "curves.csv")
    fps = [v for _, v in scalars.get("Perf/total_fps", [])]
    print(f"iterations: {len(fps)}; env steps/s median {sorted(fps)[len(fps) // 2]:.0f}" if fps else "no data")
    print(f"PPO update share of wall time: {update_share(scalars):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
