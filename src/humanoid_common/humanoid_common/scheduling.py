"""Scheduling of the control path (no ROS): the priority of node processes.

A real-time graph (config/graph.yaml's `realtime_priority`) runs every thread of every node
process under SCHED_FIFO at that one priority: the control threads, the DDS threads that
deliver their messages and the executor thread alike, so none waits behind a thread of
lower priority (a FIFO control thread above normal DDS threads inverted the priorities:
one run stalled the whole chain by 61 ms). A FIFO thread is not preempted by ordinary
processes or by the graph's other threads until it blocks, which on a 2-core machine is
what keeps the chain's hops and motor_bridge's bus cycles on time (the measurements are in
docs/benchmarks/closed_loop.md). The launcher passes the priority in RT_PRIORITY_ENV; a
lockstep graph has none (its simulator steps as fast as it can and must not starve the
machine). Below the kernel's interrupt threads (50 on PREEMPT_RT), which deliver the
network and CAN frames the graph waits for.

Without a priority, or where FIFO is refused (it needs root, CAP_SYS_NICE or an rtprio
limit), the process runs at CONTROL_NICE, so a process of normal priority beside the graph
gets a small share when both want the CPU; without even that it runs at normal priority,
and the node says which in its log.
"""

from __future__ import annotations

import os

CONTROL_NICE = -10
RT_PRIORITY_ENV = "HUMANOID_RT_PRIORITY"  # SCHED_FIFO priority of every thread; unset or 0: none
MAX_RT_PRIORITY = 49  # below PREEMPT_RT's interrupt threads (50)


def rt_priority(environ: dict[str, str] | None = None) -> int:
    """The SCHED_FIFO priority asked for in RT_PRIORITY_ENV (0: none); ValueError if it is
    not an integer in 0..MAX_RT_PRIORITY."""
    text = (os.environ if environ is None else environ).get(RT_PRIORITY_ENV, "").strip()
    try:
        value = int(text or "0")
    except ValueError:
        raise ValueError(f"{RT_PRIORITY_ENV}={text!r} is not an integer") from None
    if not 0 <= value <= MAX_RT_PRIORITY:
        raise ValueError(f"{RT_PRIORITY_ENV}={value} is outside 0..{MAX_RT_PRIORITY}")
    return value


def raise_process_priority() -> str | None:
    """Give this process the control path's priority: SCHED_FIFO at rt_priority() for every
    thread it has (threads started later inherit it), else nice CONTROL_NICE. None when
    that was granted, otherwise what the process runs at instead (for the node's log).
    ValueError for a malformed RT_PRIORITY_ENV.

    Call it once the node is built: its start-up (torch, a TorchScript warm-up, MuJoCo
    models) is seconds of CPU that under FIFO would hold a core from the graph's other
    FIFO threads of the same priority, which wait until the running one blocks."""
    priority = rt_priority()
    threads = [int(tid) for tid in os.listdir("/proc/self/task")]
    try:
        for tid in threads:  # a thread's nice value is its own on Linux
            os.setpriority(os.PRIO_PROCESS, tid, CONTROL_NICE)
    except OSError as err:
        niced = f"normal priority (nice {CONTROL_NICE} refused: {err})"
    else:
        niced = ""
    if priority == 0:
        return f"running at {niced}" if niced else None
    try:
        for tid in threads:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as err:
        return f"SCHED_FIFO {priority} refused ({err}): running at {niced or f'nice {CONTROL_NICE}'}"
    return None


def current_scheduling() -> str:
    """This thread's policy and priority in words, e.g. 'SCHED_FIFO 40' or 'nice -10'."""
    if os.sched_getscheduler(0) == os.SCHED_FIFO:
        return f"SCHED_FIFO {os.sched_getparam(0).sched_priority}"
    return f"nice {os.getpriority(os.PRIO_PROCESS, 0)}"
