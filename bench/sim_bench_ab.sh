#!/bin/sh
# Fixed-work A/B of the event-driven core (docs/benchmarks.md, "Event-driven core,
# fourth pass"): runs `sim_event_hash N EVENTS` of each given binary in turn, REPS
# rounds, and prints per binary the minimum and median CPU ns per event, every value,
# and the final-state hash (equal for builds that process the same event sequence).
# Alternating rounds spread a shared machine's load over all binaries.
#   bench/sim_bench_ab.sh N EVENTS REPS BINARY...
# e.g. bench/sim_bench_ab.sh 100000 1000000 5 /tmp/ref/build/release/bench/sim_event_hash \
#        build/release/bench/sim_event_hash
set -eu
if [ $# -lt 4 ]; then
  echo "usage: $0 N EVENTS REPS BINARY..." >&2
  exit 2
fi
N=$1; E=$2; R=$3; shift 3
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
echo "## $(date -u '+%Y-%m-%d %H:%M UTC'), N = $N, $E events, $R rounds, load at start: $(uptime | sed 's/.*load average: //')"
i=0
while [ "$i" -lt "$R" ]; do
  k=0
  for b in "$@"; do
    nice -n 5 "$b" "$N" "$E" | sed 's/.*ns\/event=\([0-9]*\).*hash=\(.*\)/\1 \2/' >> "$dir/$k"
    k=$((k + 1))
  done
  i=$((i + 1))
done
k=0
for b in "$@"; do
  echo "$b: $(sort -n "$dir/$k" | awk '{a[NR] = $1; h = $2} END {printf "min %d median %d ns/event, hash %s", a[1], a[int((NR + 1) / 2)], h}'), all: $(cut -d' ' -f1 "$dir/$k" | tr '\n' ' ')"
  k=$((k + 1))
done
echo "load at end: $(uptime | sed 's/.*load average: //')"
