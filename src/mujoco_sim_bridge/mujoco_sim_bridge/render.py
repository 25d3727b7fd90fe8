"""`ros2 run mujoco_sim_bridge render`: off-screen video of a run, no display and no ROS needed.

Two sources:
  --qpos run.npz   replay a run the node recorded (parameter record_path), on its terrain;
  (default)        simulate here: held in the harness until --release-at, then the PD
                   holding q_ref (the robot folds after about a second: it shows the
                   harness, the drop and the fall detection, not walking).
Output by the name given to --out: a folder (PNG sequence), *.gif (animated, Pillow),
or *.mp4 (needs ffmpeg on PATH). MUJOCO_GL defaults to egl (osmesa also works where
installed); set it to choose.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: it picks the GL backend once

import argparse
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import mujoco
import numpy as np

from humanoid_common.robot import load_robot_config
from mujoco_sim_bridge.config import SimConfig, load_sim_config
from mujoco_sim_bridge.recording import load_recording
from mujoco_sim_bridge.simulator import Simulator
from mujoco_sim_bridge.terrain import TerrainConfig


def output_kind(out: Path) -> str:
    """'mp4', 'gif' or 'png' (a folder of frames) from the output name."""
    suffix = out.suffix.lower()
    if suffix in (".mp4", ".gif"):
        return suffix[1:]
    if suffix:
        raise ValueError(f"--out {out}: use a folder (PNG frames), *.gif or *.mp4")
    return "png"


def simulated_frames(sim: Simulator, duration: float, release_at: float, fps: float) -> Iterator[float]:
    """Advance sim, yielding at every frame time (s): harness until release_at, then q_ref targets."""
    frame_dt, next_frame = 1.0 / fps, 0.0
    start = sim.time
    while sim.time - start < duration:
        if sim.time - start >= next_frame - 1e-9:
            next_frame += frame_dt
            yield sim.time - start
        if sim.time - start >= release_at:
            sim.set_targets(sim.robot.q_ref)  # releases the harness the first time
        sim.step(sim.steps_per_policy)


def replayed_frames(sim: Simulator, qpos: np.ndarray, times: np.ndarray) -> Iterator[float]:
    """Set recorded qpos (n, nq) frame by frame (the node records at about 30 Hz)."""
    for t, q in zip(times, qpos, strict=True):
        sim.data.qpos[:] = q
        mujoco.mj_forward(sim.model, sim.data)
        yield float(t)


class FrameWriter:
    """Writes RGB frames (h, w, 3) uint8 as PNG files, one GIF, or an mp4 through ffmpeg."""

    def __init__(self, out: Path, fps: float, width: int, height: int) -> None:
        self.out, self.fps, self.kind = out, fps, output_kind(out)
        self.count = 0
        self._gif: list[object] = []
        self._ffmpeg: subprocess.Popen[bytes] | None = None
        if self.kind == "png":
            out.mkdir(parents=True, exist_ok=True)
        elif self.kind == "mp4":
            exe = shutil.which("ffmpeg")
            if exe is None:
                raise RuntimeError("no ffmpeg on PATH for an mp4: give a folder (PNG frames) or a .gif instead")
            self._ffmpeg = subprocess.Popen(
                [exe, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{width}x{height}",
                 "-r", f"{fps}", "-i", "-", "-pix_fmt", "yuv420p", str(out)],
                stdin=subprocess.PIPE,
            )

    def write(self, rgb: np.ndarray) -> None:
        from PIL import Image

        if self.kind == "png":
            Image.fromarray(rgb).save(self.out / f"frame_{self.count:05d}.png")
        elif self.kind == "gif":
            self._gif.append(Image.fromarray(rgb))
        else:
            assert self._ffmpeg is not None and self._ffmpeg.stdin is not None
            self._ffmpeg.stdin.write(rgb.tobytes())
        self.count += 1

    def close(self) -> None:
        if self.kind == "gif" and self._gif:
            first, *rest = self._gif
            first.save(self.out, save_all=True, append_images=rest, duration=int(1000 / self.fps), loop=0)  # type: ignore[attr-defined]
        if self._ffmpeg is not None:
            assert self._ffmpeg.stdin is not None
            self._ffmpeg.stdin.close()
            if self._ffmpeg.wait() != 0:
                raise RuntimeError(f"ffmpeg failed writing {self.out}")


def render(args: argparse.Namespace) -> int:
    """Render frames to args.out; return the number of frames written."""
    robot = load_robot_config()
    config = load_sim_config(args.params) if args.params else SimConfig()
    if args.qpos:
        times, qpos, terrain = load_recording(args.qpos)
        config = SimConfig(terrain=terrain, imu=config.imu)
    elif args.terrain:
        config = SimConfig(terrain=TerrainConfig(**{**config.terrain.__dict__, "kind": args.terrain}), imu=config.imu)
    sim = Simulator(robot, config)
    frames = replayed_frames(sim, qpos, times) if args.qpos else simulated_frames(
        sim, args.duration, args.release_at, args.fps)
    writer = FrameWriter(args.out, args.fps, args.width, args.height)
    with mujoco.Renderer(sim.model, height=args.height, width=args.width) as renderer:
        for _ in frames:
            renderer.update_scene(sim.data, camera=args.camera)
            writer.write(renderer.render())
    writer.close()
    return writer.count


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="render", description="Off-screen video of a simulated or recorded run.")
    p.add_argument("--out", type=Path, default=Path("sim_frames"), help="folder (PNG frames), *.gif or *.mp4")
    p.add_argument("--qpos", type=Path, help="replay this recording (.npz from the node's record_path)")
    p.add_argument("--params", type=Path, help="parameter file (default: built-in defaults)")
    p.add_argument("--terrain", choices=("flat", "rough", "gaps"), help="override terrain.kind")
    p.add_argument("--duration", type=float, default=2.0, help="s of simulated time")
    p.add_argument("--release-at", type=float, default=0.5, help="s in the harness before release")
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--camera", default="track", help="MJCF camera name")
    args = p.parse_args(argv)
    output_kind(args.out)  # fail on a bad name before simulating
    return args


def main(argv: list[str] | None = None) -> int:
    try:
        args = parse_args(argv)
        count = render(args)
    except (ValueError, RuntimeError, FileNotFoundError, mujoco.FatalError) as err:
        print(f"render: {err}", file=sys.stderr)
        return 1
    print(f"render: wrote {count} frames to {args.out} (MUJOCO_GL={os.environ.get('MUJOCO_GL')})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
