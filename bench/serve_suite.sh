#!/usr/bin/env bash
# The measured `islc serve` configurations (docs/src/commands/serve.md; bench/RESULTS.md), one
# after the other in one session, through bench/serve.sh:
#
#   bench/serve_suite.sh [NAME...]        # default: crossing t-coarse t-reference
#
#   crossing     examples/crossing_2d.isl at its own 41 × 41 grid, 2 requests/s over 60 s,
#                suggestion search over the whole horizon, 200 adversarial replay scenarios
#   t-coarse     examples/t_intersection.isl at 15 × 15 × 15 × 5 × 7, 0.5/s over 40 s,
#                `--suggest-within 2`, 50 replay scenarios
#   t-reference  examples/t_intersection.isl at its own 31 × 31 × 31 × 7 × 11 grid, 0.5/s over
#                20 s (seed 1: 12 requests), no suggestion search (`SUGGEST=0`: each candidate
#                would be a full decision) and no replay (two full 5-D tubes per admitted vehicle)
#
# Every run has a fresh database and shares one tube cache (CACHE, default
# target/serve-bench/cache), so a route's offline tube is computed by the first run that needs
# it and read by the later ones (delete the directory to time the computation again). Results go
# to OUTDIR (default target/serve-bench/results): NAME.json (`simulate-traffic --format json`)
# and NAME.txt (the summary with the machine and its load, `uptime`, at start, ready and end).
# Needs a release build (`cargo build --release`; ISLC names another binary). The reference run
# takes tens of minutes on 2 cores: the three offline tubes, then about a minute per request.
set -euo pipefail
cd "$(dirname "$0")/.."
cache=${CACHE:-target/serve-bench/cache}
outdir=${OUTDIR:-target/serve-bench/results}
mkdir -p "$cache" "$outdir"
names=("$@")
if [[ ${#names[@]} -eq 0 ]]; then names=(crossing t-coarse t-reference); fi
machine="$(nproc) cores, $(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -1), $(free -g | awk '/^Mem:/ {print $2}') GiB"
for name in "${names[@]}"; do
    case $name in
        crossing)
            args=(examples/crossing_2d.isl 2 60) env=(SCENARIOS=200) flags=() ;;
        t-coarse)
            args=(examples/t_intersection.isl 0.5 40) env=(SCENARIOS=50 SUGGEST=2)
            flags=(--grid x=15,y=15,theta=15,delta=5,v=7) ;;
        t-reference)
            args=(examples/t_intersection.isl 0.5 20) env=(SCENARIOS=0 SUGGEST=0) flags=() ;;
        *)
            echo "bench/serve_suite.sh: unknown configuration $name (crossing, t-coarse, t-reference)" >&2
            exit 2 ;;
    esac
    echo "== $name: bench/serve.sh ${args[*]} ${flags[*]} --cache $cache (${env[*]}); $(date -u +%FT%TZ); $machine" \
        | tee "$outdir/$name.txt"
    env "${env[@]}" OUT="$outdir/$name.json" bench/serve.sh "${args[@]}" "${flags[@]}" --cache "$cache" \
        2>&1 | tee -a "$outdir/$name.txt"
done
