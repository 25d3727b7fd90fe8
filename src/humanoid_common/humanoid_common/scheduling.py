"""Scheduling of the control path (no ROS): the priority of node processes.

A node process runs at CONTROL_NICE, all its threads alike (the DDS threads deliver the
control messages, so they must not wait behind the control thread or the other way
round), so a process of normal priority beside the graph gets a small share when both
want the CPU. It needs root or CAP_SYS_NICE (or a nice limit); without, the node says
so once and runs at normal priority. Not SCHED_FIFO for the control threads: tried, a
real-time thread that waits for the GIL or for a DDS thread of normal priority inverts
the priorities (a run on the idle machine stalled the whole chain by 61 ms).
"""

from __future__ import annotations

import os
from typing import Any

CONTROL_NICE = -10


def raise_process_priority(logger: Any = None) -> bool:
    """Lower this process's nice value to CONTROL_NICE; False (with a warning) if not allowed."""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, CONTROL_NICE)
        return True
    except (PermissionError, OSError) as err:
        if logger is not None:
            logger.warning(f"running at normal priority (nice {CONTROL_NICE} refused: {err})")
        return False
