#!/usr/bin/env python3
"""Benchmark of the whole graph in real time with the committed policy walking, printing figures.

Starts `launch_graph` (config/graph.yaml; `--bridge can` for the CAN path), waits for the
release, drives humanoid_common.realtime_run.walk_script (stand, 0.5 m/s, 1.0 m/s, a turn,
stop) and prints: the policy's tick rate (joint_targets per second), damping trips and
falls (and the window's other warnings and errors, as events), the latency of each hop
(sensor -> estimator -> planner -> policy, from the stamps the chain carries and the
middleware's write times; see realtime_run's docstring), the bridge's receipt of the
targets (its diagnostics), each node's CPU share of one core and the load average.
Nothing else should run beside it.

Usage:  source scripts/env.sh && python scripts/bench_closed_loop.py [--seconds 60] [--bridge can] [--runs 1]
        [--single-process]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from humanoid_common.realtime_run import run_graph


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=60.0, help="command script length, wall s")
    parser.add_argument("--bridge", choices=("sim", "can"), default="sim")
    parser.add_argument("--runs", type=int, default=1)
    parser.add_argument("--graph", help="graph file passed to launch_graph --graph (default config/graph.yaml)")
    parser.add_argument("--domain", type=int, default=97)
    parser.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                        help="passed to launch_graph --set")
    parser.add_argument("--single-process", action="store_true",
                        help="launch_graph --single-process: every node in one process (CPU: the one process)")
    args = parser.parse_args()
    launch = ["--bridge", args.bridge, *(["--graph", args.graph] if args.graph else []),
              *(a for s in args.set for a in ("--set", s)),
              *(["--single-process"] if args.single_process else [])]
    failed = 0
    for run in range(args.runs):
        try:
            report = run_graph(args.domain, args.seconds, launch, log=Path(f"/tmp/bench_closed_loop_run{run + 1}.log"))
        except RuntimeError as err:  # the graph did not start: say so and go on with the next run
            print(f"--- run {run + 1} of {args.runs}: {err}", flush=True)
            failed += 1
            continue
        print(f"--- run {run + 1} of {args.runs}: launch_graph {' '.join(launch)}")
        print("\n".join(report.lines()), flush=True)
        failed += bool(report.trips or report.fell)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
