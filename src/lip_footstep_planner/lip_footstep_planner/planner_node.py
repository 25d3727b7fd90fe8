"""Entry point of `ros2 run lip_footstep_planner footstep_planner` (stub until its issue lands)."""

from __future__ import annotations

from humanoid_common.stub_node import run_stub


def main(args: list[str] | None = None) -> None:
    run_stub("footstep_planner", "the footstep planner node", args)


if __name__ == "__main__":
    main()
