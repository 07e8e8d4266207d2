#!/bin/sh
# Movie throughput of `shakelab piv` on 1 and 2 threads (issue 14: 2 threads >= 1.7x
# one on an idle machine), with the CPU time per pair, so that a run on a shared
# machine still says what parallelism costs:
#   bench/piv_movie_threads.sh [BUILD_DIR] [REFERENCE_BUILD_DIR] [ROUNDS]
# BUILD_DIR defaults to build/release; REFERENCE_BUILD_DIR (optional) holds another
# version's shakelab, run alternately with this one's (same minute, same load);
# ROUNDS (default 3) runs of each binary x thread count, interleaved.
# The movie: 21 frames 1024x1024 PNG (20 pairs), `piv-synth --flow rolls --noise
# 0.01`, made once. Prints one row per run (wall s, user + sys CPU s, CPU ms per
# pair, the 1-minute load average before the run) and a summary per binary: best
# wall per thread count, the 1 -> 2 thread wall ratio, and the median 2-thread CPU
# over the median 1-thread CPU (the overhead of parallelism: 1.00 = none).
# About 1 minute per round with a reference build on an idle machine.
set -eu
B=${1:-build/release}
R=${2:-}
ROUNDS=${3:-3}
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
load() { cut -d' ' -f1 /proc/loadavg; }
echo "## piv_movie_threads $(date -u '+%Y-%m-%d %H:%M UTC'), $(nproc) cores, load at start $(load)"
"$B/shakelab" piv-synth -o "$T/mov" --width 1024 --height 1024 --flow rolls --frames 21 --noise 0.01 >/dev/null
echo "| round | binary | threads | load before | wall s | CPU s (user + sys) | CPU ms per pair |"
echo "|---|---|---|---|---|---|---|"
for round in $(seq "$ROUNDS"); do
  k=0
  for bin in "$B/shakelab" ${R:+$R/shakelab}; do
    k=$((k + 1))
    for th in 1 2; do
      l=$(load)
      /usr/bin/time -f "%e %U %S" -o "$T/time" "$bin" piv "$T/mov_%04d.png" -o "$T/m.h5" -q --threads "$th" \
        >/dev/null 2>&1
      rm -f "$T/m.h5"
      set -- $(cat "$T/time")
      cpu=$(echo "$2 $3" | awk '{printf "%.2f", $1 + $2}')
      echo "$k $th $1 $cpu" >> "$T/rows"
      echo "| $round | $bin | $th | $l | $1 | $cpu | $(echo "$cpu" | awk '{printf "%.0f", $1 * 1000 / 20}') |"
    done
  done
done
echo
echo "| binary | best wall 1 thread s | best wall 2 threads s | 1 -> 2 wall ratio | median CPU 1 thread s | median CPU 2 threads s | CPU 2 / CPU 1 |"
echo "|---|---|---|---|---|---|---|"
k=0
for bin in "$B/shakelab" ${R:+$R/shakelab}; do
  k=$((k + 1))
  awk -v k="$k" -v bin="$bin" '
    $1 == k { n[$2]++; w[$2, n[$2]] = $3; c[$2, n[$2]] = $4 }
    function best(t,   i, b) { b = 1e9; for (i = 1; i <= n[t]; i++) if (w[t, i] < b) b = w[t, i]; return b }
    function med(t,   i, j, x, a, m) {
      m = n[t]; for (i = 1; i <= m; i++) a[i] = c[t, i]
      for (i = 1; i <= m; i++) for (j = i + 1; j <= m; j++) if (a[j] < a[i]) { x = a[i]; a[i] = a[j]; a[j] = x }
      return m % 2 ? a[(m + 1) / 2] : (a[m / 2] + a[m / 2 + 1]) / 2 }
    END { printf "| %s | %.2f | %.2f | %.2f | %.2f | %.2f | %.3f |\n", bin, best(1), best(2), best(1) / best(2),
          med(1), med(2), med(2) / med(1) }' "$T/rows"
done
echo
echo "load at end: $(load)"
