#!/usr/bin/env bash
# Cache-hit runs of the reference scenario, alternating two islc builds on one populated cache:
# the wall time, the cached passes' read time (from report.json) and the solved passes (0 on a
# full hit). Usage: bench/cache_reads.sh OLD_ISLC NEW_ISLC [ROUNDS]
# The cache and results go to $WORK (default target/cache-reads); the first call populates the
# cache with NEW_ISLC (a full first run: minutes on the reference grid).
set -euo pipefail
old=${1:?old islc}; new=${2:?new islc}; rounds=${3:-2}
work=${WORK:-target/cache-reads}
mkdir -p "$work"
file=examples/t_intersection.isl
if [ ! -d "$work/cache" ]; then
  "$new" verify "$file" --cache "$work/cache" --out "$work/out" --quiet > /dev/null
fi
for _ in $(seq "$rounds"); do
  for b in old new; do
    bin=$old; [ "$b" = new ] && bin=$new
    s=$(date +%s.%N)
    "$bin" verify "$file" --cache "$work/cache" --out "$work/out" --quiet > /dev/null 2>&1 || true
    e=$(date +%s.%N)
    python3 - "$work/out/report.json" "$b" "$s" "$e" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
passes = [p for v in r["vehicles"] for p in v["passes"]]
reads = sum(p["seconds"] for p in passes if p["cached"])
solved = sum(1 for p in passes if not p["cached"])
load = open("/proc/loadavg").read().split()[0]
print(f"{sys.argv[2]}: wall {float(sys.argv[4]) - float(sys.argv[3]):.1f} s, cache reads {reads:.2f} s, "
      f"solved passes {solved}, load {load}")
PY
  done
done
