"""Raw terminal input for the keyboard teleop: one key at a time, restored on every exit."""

from __future__ import annotations

import os
import select
import signal
import sys
import termios
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TextIO


class NotATerminalError(RuntimeError):
    """stdin is not a terminal (piped, redirected or started by a launcher)."""


def raw_attributes(attrs: list) -> list:  # type: ignore[type-arg]
    """Terminal attributes for key-at-a-time input, from the current ones.

    Like cfmakeraw, except that output processing (OPOST) stays on so printed lines still
    start at the left margin. ISIG is off, so Ctrl-C arrives as a key and the teleop can
    stop the robot and quit in order instead of dying mid-command.
    """
    new = list(attrs)
    new[0] &= ~(termios.IGNBRK | termios.BRKINT | termios.PARMRK | termios.ISTRIP
                | termios.INLCR | termios.IGNCR | termios.ICRNL | termios.IXON)
    new[3] &= ~(termios.ECHO | termios.ECHONL | termios.ICANON | termios.ISIG | termios.IEXTEN)
    new[6] = list(attrs[6])
    new[6][termios.VMIN] = 1  # read() returns after one byte...
    new[6][termios.VTIME] = 0  # ...with no inter-byte timer (select() does the waiting)
    return new


@contextmanager
def raw_terminal(stream: TextIO = sys.stdin) -> Iterator[int]:
    """Put a tty into raw mode for the block; restore its settings however the block ends.

    SIGTERM and SIGHUP are turned into SystemExit inside the block so that `finally`
    runs and the user's shell is not left without echo. Raises NotATerminalError when the
    stream is not a tty.
    """
    fd = stream.fileno()
    if not os.isatty(fd):
        raise NotATerminalError("stdin is not a terminal")
    saved = termios.tcgetattr(fd)

    def _exit(signum: int, _frame: object) -> None:
        raise SystemExit(128 + signum)

    previous = {s: signal.signal(s, _exit) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        termios.tcsetattr(fd, termios.TCSADRAIN, raw_attributes(saved))
        yield fd
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def read_key(fd: int, timeout: float) -> str | None:
    """One key from a raw tty, or None if none arrives within timeout seconds.

    Escape sequences (arrow keys) come back as one multi-character string so they are
    reported as a single unknown key rather than three.
    """
    ready, _, _ = select.select([fd], [], [], max(0.0, timeout))
    if not ready:
        return None
    data = os.read(fd, 1)
    if not data:
        return "\x04"  # end of file: the terminal went away, treat as quit
    if data == b"\x1b":
        # Gather the rest of an escape sequence that is already waiting.
        while select.select([fd], [], [], 0.01)[0]:
            more = os.read(fd, 1)
            if not more:
                break
            data += more
    return data.decode("utf-8", errors="replace")
