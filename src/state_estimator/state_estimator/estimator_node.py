"""Entry point of `ros2 run state_estimator state_estimator` (stub until its issue lands)."""

from __future__ import annotations

from humanoid_common.stub_node import run_stub


def main(args: list[str] | None = None) -> None:
    run_stub("state_estimator", "the state estimator node", args)


if __name__ == "__main__":
    main()
