"""Entry point of `ros2 run rl_locomotion_policy policy` (stub until its issue lands)."""

from __future__ import annotations

from humanoid_common.stub_node import run_stub


def main(args: list[str] | None = None) -> None:
    run_stub("policy", "the policy node", args)


if __name__ == "__main__":
    main()
