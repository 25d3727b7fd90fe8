"""`ros2 run` for machines without ros2cli: run <package> <executable> [args...].

Resolves lib/<package>/<executable> through the ament index and replaces this process.
"""

from __future__ import annotations

import os
import sys

from humanoid_common.graph import GraphError, find_executable


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) < 2:
        print("usage: run <package> <executable> [arguments...]", file=sys.stderr)
        return 2
    try:
        path = find_executable(argv[0], argv[1])
    except GraphError as err:
        print(f"run: {err}", file=sys.stderr)
        return 2
    os.execv(str(path), [str(path), *argv[2:]])
    return 0  # not reached


if __name__ == "__main__":
    sys.exit(main())
