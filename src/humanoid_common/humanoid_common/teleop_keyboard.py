"""Placeholder entry point; the real tool lands with its issue."""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    print(f"{__name__}: not implemented yet", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
