"""Entry point of `ros2 run mujoco_sim_bridge sim_bridge` (stub until its issue lands)."""

from __future__ import annotations

from humanoid_common.stub_node import run_stub


def main(args: list[str] | None = None) -> None:
    run_stub("sim_bridge", "the MuJoCo simulation bridge", args)


if __name__ == "__main__":
    main()
