"""Scheduling of the control path (no ROS): priorities for node processes and control threads.

A node process runs at CONTROL_NICE (its DDS threads too: they deliver the control
messages); its control thread at CONTROL_FIFO_PRIORITY of SCHED_FIFO, so a busy process
beside the graph cannot hold a control period back by a scheduler time slice (tens of ms
under CFS). Both need root or CAP_SYS_NICE (or rtprio and nice limits); without, the node
says so once and runs at normal priority.
"""

from __future__ import annotations

import os
from typing import Any

CONTROL_NICE = -10
CONTROL_FIFO_PRIORITY = 10  # low among real-time priorities: above every normal process


def raise_process_priority(logger: Any = None) -> bool:
    """Lower this process's nice value to CONTROL_NICE; False (with a warning) if not allowed."""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, CONTROL_NICE)
        return True
    except (PermissionError, OSError) as err:
        if logger is not None:
            logger.warning(f"running at normal priority (nice {CONTROL_NICE} refused: {err})")
        return False


def raise_thread_priority(logger: Any = None) -> bool:
    """Make the calling thread SCHED_FIFO at CONTROL_FIFO_PRIORITY; False (warning) if refused.
    Safe for threads that do bounded work per event and then block, as control threads do."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(CONTROL_FIFO_PRIORITY))
        return True
    except (PermissionError, OSError, AttributeError) as err:
        if logger is not None:
            logger.warning(f"control thread at normal priority (SCHED_FIFO {CONTROL_FIFO_PRIORITY} refused: {err})")
        return False
