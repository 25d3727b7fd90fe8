"""Entry point of `ros2 run motor_bridge motor_emulator` (stub until its issue lands)."""

from __future__ import annotations

from humanoid_common.stub_node import run_stub


def main(args: list[str] | None = None) -> None:
    run_stub("motor_emulator", "the motor emulator", args)


if __name__ == "__main__":
    main()
