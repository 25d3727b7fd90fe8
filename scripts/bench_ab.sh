#!/usr/bin/env bash
# Side-by-side benchmark of uncommitted changes: N pairs of 30 s runs of the default graph,
# alternating the working tree ("new") and HEAD ("old", the changes stashed meanwhile), one
# line per run. Nothing else should run beside it; the stash is popped after every pair and
# on interrupt.
#   bash scripts/bench_ab.sh [PAIRS] [extra bench_closed_loop.py arguments]
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck disable=SC1091
source scripts/env.sh >/dev/null
pairs="${1:-4}"; shift || true
one() {
  python scripts/bench_closed_loop.py --seconds 30 "${@:2}" 2>&1 | python3 -c "
import re, sys
text = sys.stdin.read()
def get(pattern):
    found = re.search(pattern, text)
    return found[1] if found else '?'
print('$1', get(r'= ([\d.]+) Hz'), 'Hz, trips', get(r'trips (\d+)'), '| median ms: estimator',
      get(r'estimator out.*?median ([\d.]+)'), 'planner', get(r'planner out.*?median ([\d.]+)'),
      'targets', get(r'policy out.*?median ([\d.]+)'), '(p99', get(r'policy out.*?p99 ([\d.]+)') + ') | all nodes',
      get(r'all nodes\s+([\d.]+)'), '% (' + ', '.join(f'{n} {c}' for n, c in re.findall(r'CPU (\w+?)\s+([\d.]+) %', text)
                                        if n != 'all') + ') | load', get(r'load average ([\d.]+)'))"
}
git diff HEAD --quiet && { echo "no uncommitted changes to compare" >&2; exit 2; }
trap 'git stash list | grep -q bench_ab && git stash pop -q' EXIT
for _ in $(seq 1 "$pairs"); do
  one new "$@"
  git stash push -q -m bench_ab
  one old "$@"
  git stash pop -q
done
