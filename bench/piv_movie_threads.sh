#!/bin/sh
# Movie throughput of `shakelab piv` on 1 and 2 threads (issue 14: 2 threads >= 1.7x
# one on an idle machine), with the CPU time per pair, so that a run on a shared
# machine still says what parallelism costs:
#   bench/piv_movie_threads.sh [BUILD_DIR] [REFERENCE_BUILD_DIR] [ROUNDS]
# BUILD_DIR defaults to build/release; REFERENCE_BUILD_DIR (optional) holds another
# version's shakelab, run alternately with this one's (same minute, same load);
# ROUNDS (default 3) runs of each binary x thread count, interleaved.
# The movie: 21 frames 1024x1024 (20 pairs), `piv-synth --flow rolls --noise 0.01`,
# made once, as PNG frames and (the same pixels) as an HDF5 stack (`--h5`: issue
# 14's own case, which decodes far cheaper than PNG); INPUTS (default "png h5")
# picks. Prints one row per run (wall s, user + sys CPU s, CPU ms per pair, page
# faults, the 1-minute load average before the run) and a summary per input and
# binary: best wall per thread count, the 1 -> 2 thread wall ratio, pairs/s of the
# best 2-thread run, and the median 2-thread CPU over the median 1-thread CPU (the
# overhead of parallelism: 1.00 = none). Each round runs 1 and 2 threads of each
# binary in turn, alternating, so that a change of load hits both.
# About 2 minutes per round with a reference build on an idle machine.
set -eu
B=${1:-build/release}
R=${2:-}
ROUNDS=${3:-3}
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
load() { cut -d' ' -f1 /proc/loadavg; }
echo "## piv_movie_threads $(date -u '+%Y-%m-%d %H:%M UTC'), $(nproc) cores, load at start $(load)"
INPUTS=${INPUTS:-png h5}
"$B/shakelab" piv-synth -o "$T/mov" --width 1024 --height 1024 --flow rolls --frames 21 --noise 0.01 \
  --h5 "$T/mov.h5" >/dev/null
# page faults: perf stat where it is allowed, else "-"
faults() {
  if perf stat -x, -e page-faults -o "$T/pf" true >/dev/null 2>&1; then
    perf stat -x, -e page-faults -o "$T/pf" "$@" && grep page-faults "$T/pf" | cut -d, -f1
  else
    "$@" && echo -
  fi
}
echo "| round | input | binary | threads | load before | wall s | CPU s (user + sys) | CPU ms per pair | page faults |"
echo "|---|---|---|---|---|---|---|---|---|"
for round in $(seq "$ROUNDS"); do
  for input in $INPUTS; do
    src="$T/mov_%04d.png"
    [ "$input" = h5 ] && src="$T/mov.h5"
    k=0
    for bin in "$B/shakelab" ${R:+$R/shakelab}; do
      k=$((k + 1))
      for th in 1 2; do
        l=$(load)
        pf=$(faults /usr/bin/time -f "%e %U %S" -o "$T/time" "$bin" piv "$src" -o "$T/m.h5" -q --threads "$th" \
          2>/dev/null)
        rm -f "$T/m.h5" "$T/m_mean.png"
        set -- $(cat "$T/time")
        cpu=$(echo "$2 $3" | awk '{printf "%.2f", $1 + $2}')
        echo "$input $k $th $1 $cpu" >> "$T/rows"
        echo "| $round | $input | $bin | $th | $l | $1 | $cpu | $(echo "$cpu" | awk '{printf "%.0f", $1 * 1000 / 20}') | $pf |"
      done
    done
  done
done
echo
echo "| input | binary | best wall 1 thread s | best wall 2 threads s | 1 -> 2 wall ratio | pairs/s (best, 2 threads) | median CPU 1 thread s | median CPU 2 threads s | CPU 2 / CPU 1 |"
echo "|---|---|---|---|---|---|---|---|---|"
for input in $INPUTS; do
k=0
for bin in "$B/shakelab" ${R:+$R/shakelab}; do
  k=$((k + 1))
  awk -v k="$k" -v bin="$bin" -v input="$input" '
    $1 == input && $2 == k { n[$3]++; w[$3, n[$3]] = $4; c[$3, n[$3]] = $5 }
    function best(t,   i, b) { b = 1e9; for (i = 1; i <= n[t]; i++) if (w[t, i] < b) b = w[t, i]; return b }
    function med(t,   i, j, x, a, m) {
      m = n[t]; for (i = 1; i <= m; i++) a[i] = c[t, i]
      for (i = 1; i <= m; i++) for (j = i + 1; j <= m; j++) if (a[j] < a[i]) { x = a[i]; a[i] = a[j]; a[j] = x }
      return m % 2 ? a[(m + 1) / 2] : (a[m / 2] + a[m / 2 + 1]) / 2 }
    END { printf "| %s | %s | %.2f | %.2f | %.2f | %.1f | %.2f | %.2f | %.3f |\n", input, bin, best(1), best(2),
          best(1) / best(2), 20 / best(2), med(1), med(2), med(2) / med(1) }' "$T/rows"
done
done
echo
echo "load at end: $(load)"
