"""The control path's scheduling: SCHED_FIFO for every thread where a priority is asked for
and allowed, nice otherwise, and a reason whenever the process gets less than it asked for.
Each case runs in a child process: the test run keeps its own scheduling."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from humanoid_common.scheduling import CONTROL_NICE, MAX_RT_PRIORITY, RT_PRIORITY_ENV, rt_priority

# A thread started before the call and one started after it report their own policy,
# priority and nice value (each thread has its own on Linux), then the calling thread.
_CHILD = """
import os, threading
from humanoid_common import scheduling as s
def policy():
    return f"{os.sched_getscheduler(0)}:{os.sched_getparam(0).sched_priority}:{os.getpriority(os.PRIO_PROCESS, 0)}"
go, seen = threading.Event(), {}
def before():
    go.wait(); seen["before"] = policy()
t = threading.Thread(target=before); t.start()
problem = s.raise_process_priority()
go.set(); t.join()
after = threading.Thread(target=lambda: seen.__setitem__("after", policy())); after.start(); after.join()
print(repr(problem))
print(seen["before"], seen["after"], policy())
print(s.current_scheduling())
"""


def _child(priority: str | None) -> list[str]:
    env = {k: v for k, v in os.environ.items() if k != RT_PRIORITY_ENV}
    if priority is not None:
        env[RT_PRIORITY_ENV] = priority
    env["PYTHONPATH"] = os.pathsep.join(sys.path)
    return subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True, check=True,
                          env=env).stdout.splitlines()


@pytest.mark.skipif(os.geteuid() != 0, reason="SCHED_FIFO and a negative nice need root")
def test_every_thread_runs_fifo_at_the_asked_priority_and_threads_started_later_inherit_it() -> None:
    problem, policies, words = _child("30")
    fifo = f"{os.SCHED_FIFO}:30:{CONTROL_NICE}"
    assert problem == "None"
    assert policies.split() == [fifo, fifo, fifo]
    assert words == "SCHED_FIFO 30"


@pytest.mark.skipif(os.geteuid() != 0, reason="a negative nice needs root")
def test_without_a_priority_the_process_runs_at_the_control_nice_value() -> None:
    problem, policies, words = _child(None)
    other = f"{os.SCHED_OTHER}:0:{CONTROL_NICE}"
    assert problem == "None"
    assert policies.split() == [other, other, other]
    assert words == f"nice {CONTROL_NICE}"


@pytest.mark.skipif(os.geteuid() == 0, reason="root may raise its priority")
def test_where_fifo_is_refused_the_process_says_why_and_what_it_runs_at() -> None:
    problem, policies, _ = _child("30")
    assert "SCHED_FIFO 30 refused" in problem and "normal priority" in problem
    assert policies.split()[0].startswith(f"{os.SCHED_OTHER}:0:")


def test_a_malformed_priority_is_a_configuration_error() -> None:
    assert rt_priority({}) == 0 and rt_priority({RT_PRIORITY_ENV: " 12 "}) == 12
    for text, message in (("high", "not an integer"), ("-1", "outside"), (str(MAX_RT_PRIORITY + 1), "outside")):
        with pytest.raises(ValueError, match=message):
            rt_priority({RT_PRIORITY_ENV: text})
