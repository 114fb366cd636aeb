#!/usr/bin/env bash
# Admission latency and throughput of `islc serve` under the Poisson client.
#
#   bench/serve.sh FILE RATE DURATION [flags...]
#
# Starts `islc serve FILE flags...` (release build) on a free port with a fresh database, waits
# until it is ready, runs `islc simulate-traffic FILE --rate RATE --duration DURATION flags...`
# against it (human summary on stdout, JSON in $OUT, default /tmp/islc-serve-bench.json), and
# stops the server. Flags are given to both commands, so only flags both take belong here:
# `--grid`, `--grid-scale`, `--accuracy`, `--cache`, `--no-cache`. Environment: SCENARIOS
# (adversarial replay scenarios, default 100; 0 skips the replay), SUGGEST (the server's
# `--suggest-within`, seconds; default the horizon), SEED (default 1), FAST (0: the server runs
# with `--no-fast-path`, every request decided by the solve; default 1), SUBS (0: the server runs
# with `--no-sub-windows`, the fast path tries only each route's whole window), INLINE (1: the
# server runs with `--inline-solves`, each solve holding the queue), REALTIME (1: the client
# sends each request at its arrival, `--real-time`, instead of all at once). The machine's load
# (`uptime`) is printed before the server starts, when it is ready and after the client ends: the
# times mean little without it. `bench/serve_suite.sh` runs the measured configurations.
set -euo pipefail
file=$1 rate=$2 duration=$3
shift 3
bin=${ISLC:-target/release/islc}
out=${OUT:-/tmp/islc-serve-bench.json}
dir=$(mktemp -d)
echo "bench: load at start: $(uptime)"
suggest=()
if [[ -n "${SUGGEST:-}" ]]; then suggest=(--suggest-within "$SUGGEST"); fi
if [[ "${FAST:-1}" == 0 ]]; then suggest+=(--no-fast-path); fi
if [[ "${SUBS:-1}" == 0 ]]; then suggest+=(--no-sub-windows); fi
if [[ "${INLINE:-0}" == 1 ]]; then suggest+=(--inline-solves); fi
"$bin" serve "$file" --listen 127.0.0.1:0 --db "$dir/bench.db" --color never "${suggest[@]}" "$@" \
    >"$dir/serve.out" 2>"$dir/serve.err" &
pid=$!
trap 'kill "$pid" 2>/dev/null || true; wait "$pid" 2>/dev/null || true; rm -rf "$dir"' EXIT
started=$(date +%s)
until grep -q 'islc serve: ready' "$dir/serve.out" 2>/dev/null; do
    if ! kill -0 "$pid" 2>/dev/null; then cat "$dir/serve.err" >&2; exit 1; fi
    sleep 0.5
done
url=$(sed -n 's/^islc serve: listening on //p' "$dir/serve.out")
echo "bench: $file ready at $url after $(( $(date +%s) - started )) s (offline tubes loaded or computed)"
echo "bench: load when ready: $(uptime)"
client=()
if [[ "${REALTIME:-0}" == 1 ]]; then client+=(--real-time); fi
"$bin" simulate-traffic "$file" --rate "$rate" --duration "$duration" --server "$url" "${client[@]}" \
    --scenarios "${SCENARIOS:-100}" --seed "${SEED:-1}" --color never "$@" --format json >"$out" || true
echo "bench: load at the end: $(uptime)"
python3 - "$out" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
ms = lambda x: f"{1e3 * x:.1f} ms"
print(f"requests {r['requests']} (rate {r['rate']}/s over {r['duration']} s): admitted {r['admitted']}, refused {r['refused']}, errors {len(r['errors'])}")
d, t = r["decision"], r["round_trip"]
print(f"decision: median {ms(d['median'])}, p95 {ms(d['p95'])}, max {ms(d['max'])}")
da, dr = r["decision_admitted"], r["decision_refused"]
print(f"  admissions: median {ms(da['median'])}, p95 {ms(da['p95'])}; refusals (with the search): median {ms(dr['median'])}, p95 {ms(dr['p95'])}")
df, dsl = r["decision_fast"], r["decision_slow"]
us = lambda x: f"{1e6 * x:.0f} µs"
print(f"  fast path: {r['fast']} answers, median {us(df['median'])}, p95 {us(df['p95'])}, max {us(df['max'])}; slow path: median {ms(dsl['median'])}, p95 {ms(dsl['p95'])}, max {ms(dsl['max'])}")
print(f"round trip (POST): median {ms(t['median'])}, p95 {ms(t['p95'])}; {r.get('waited', 0)} waited for their solve; throughput {r['throughput']:.2f} requests/s over {r['wall_seconds']:.1f} s")
a = r.get("adversarial")
if a:
    print(f"replay: {len(r['mismatches'])} mismatches, {len(r['fast_only'])} fast-path admissions the solve would refuse; {a['scenarios']} adversarial scenarios, min distance {a['min_distance']}, violations {len(a['violations'])}, trapped {a['trapped']}")
PY
