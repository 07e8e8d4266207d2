#!/bin/sh
# The speed figures of docs/benchmarks.md (issue 14) in one run:
#   bench/run_all.sh [BUILD_DIR] [REFERENCE_BUILD_DIR]
# BUILD_DIR defaults to build/release. REFERENCE_BUILD_DIR (optional) is the build
# directory of another version (e.g. main before issue 14) whose shakelab, piv_bench
# and sim_bench run beside this one's, so that before/after ratios come from the
# same run.
# Prints: machine load; start-up (--help, one-pair piv) against a bare process;
# PIV analysis per pair vs the FFT floor on 1 and 2 threads; movie throughput; the
# simulator's events/s and collisions/s for the fluid (N = 10^3 ... 10^5) and the
# study's cases; the load again at the end. Takes about 3-5 minutes on 2 cores.
# STARTUP_ONLY=1: only the start-up tables (wall, CPU, page faults): about a minute,
# four with a reference build (its run-by-run alternating CPU table; STARTUP_ALTERNATE=N
# rounds, default 40, 0 = off).
set -eu
B=${1:-build/release}
R=${2:-}
REF=${R:+$R/shakelab}
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
echo "## run_all $(date -u '+%Y-%m-%d %H:%M UTC'), $(nproc) cores"
echo "load at start: $(uptime | sed 's/.*load average: //')"

# Wall time of the best of 7 runs of a command, ms (start-up is a few ms: the
# minimum is the undisturbed cost on a shared machine).
best_ms() {
  best=999999999
  for i in 1 2 3 4 5 6 7; do
    s=$(date +%s%N); "$@" >/dev/null 2>&1 || true; e=$(date +%s%N)
    t=$(( (e - s) / 1000 ))
    [ "$t" -lt "$best" ] && best=$t
  done
  echo "$best" | awk '{printf "%.1f", $1 / 1000}'
}

echo
echo "### start-up (best of 7, wall ms)"
"$B/shakelab" piv-synth -o "$T/small" --width 128 --height 128 --flow uniform >/dev/null
# The movie as PNG frames and, the same pixels, as an HDF5 stack (issue 14's own case).
[ "${STARTUP_ONLY:-0}" = 1 ] || "$B/shakelab" piv-synth -o "$T/mov" --width 1024 --height 1024 --flow rolls --frames 21 --noise 0.01 --h5 "$T/mov.h5" >/dev/null
# Libraries: those the program is linked against (ldd), and those `--help` and a
# one-pair run really load (glibc's loader trace; libhdf5 and the image module are
# loaded on first use, not at start).
loaded() { LD_DEBUG=files "$@" 2>&1 >/dev/null | grep -c 'generating link map' || true; }
# `info` on a PNG reads one image and touches no HDF5 file; `piv` always writes an
# .h5 file (-o is required), so a one-pair run loads libhdf5.
PAIR="piv $T/small_a.png $T/small_b.png -o $T/p.h5 -q --threads 1"
echo "| binary | linked (ldd) | loaded by --help | loaded by one pair | /bin/true | --help | --help - true | piv --help | info a.png | one 128^2 pair piv | same, --no-pictures |"
echo "|---|---|---|---|---|---|---|---|---|---|---|"
for bin in "$B/shakelab" $REF; do
  libs=$(ldd "$bin" | wc -l)
  lh=$(loaded "$bin" --help)
  # shellcheck disable=SC2086
  lp=$(loaded "$bin" $PAIR --no-pictures)
  t0=$(best_ms /bin/true)
  th=$(best_ms "$bin" --help)
  ts=$(best_ms "$bin" piv --help)
  ti=$(best_ms "$bin" info "$T/small_a.png")
  # shellcheck disable=SC2086
  tp=$(best_ms "$bin" $PAIR)
  # shellcheck disable=SC2086
  tn=$(best_ms "$bin" $PAIR --no-pictures)
  echo "| $bin | $libs | $lh | $lp | $t0 | $th | $(echo "$th $t0" | awk '{printf "%.1f", $1 - $2}') | $ts | $ti | $tp | $tn |"
done
# CPU time (perf stat task-clock, mean of STARTUP_RUNS runs, default 100) counts only
# this process's own work, so it moves less than wall time with the machine's load
# (it still grows with it: caches and the core are shared); both binaries run in the
# same minute. "- true" columns: minus /bin/true's, the overhead of the program. Needs perf.
RUNS=${STARTUP_RUNS:-100}
cpu_ms() {
  perf stat -x, -r "$RUNS" -e task-clock "$@" 2>&1 >/dev/null | awk -F, '/task-clock/ {printf "%.1f", $1}'
}
over() { echo "$1 $2" | awk '{printf "%.1f", $1 - $2}'; }
if command -v perf >/dev/null 2>&1 && perf stat -e task-clock true >/dev/null 2>&1; then
  echo
  echo "### start-up CPU ms (perf stat task-clock, mean of $RUNS; one-pair runs: mean of 20)"
  echo "| binary | /bin/true | --help | --help - true | piv --help - true | info a.png - true | one 128^2 pair piv | same, --no-pictures | --no-pictures - true |"
  echo "|---|---|---|---|---|---|---|---|---|"
  for bin in "$B/shakelab" $REF; do
    c0=$(cpu_ms /bin/true)
    ch=$(cpu_ms "$bin" --help)
    cs=$(cpu_ms "$bin" piv --help)
    ci=$(cpu_ms "$bin" info "$T/small_a.png")
    # shellcheck disable=SC2086
    cp=$(RUNS=20 cpu_ms "$bin" $PAIR)
    # shellcheck disable=SC2086
    cn=$(RUNS=20 cpu_ms "$bin" $PAIR --no-pictures)
    echo "| $bin | $c0 | $ch | $(over "$ch" "$c0") | $(over "$cs" "$c0") | $(over "$ci" "$c0") | $cp | $cn | $(over "$cn" "$c0") |"
  done
fi
# With a reference build: CPU time with the two builds alternating run by run
# (STARTUP_ALTERNATE rounds, default 40; 0 = off), medians. On a loaded machine the
# means above drift with the other work by +-25 % between one binary's 20-100 runs
# and the next's; alternating puts both under the same load (--help, the same code
# in both, then measures the same).
ALT=${STARTUP_ALTERNATE:-40}
if [ -n "$REF" ] && [ "$ALT" -gt 0 ] && command -v perf >/dev/null 2>&1 && perf stat -e task-clock true >/dev/null 2>&1; then
  one_ms() { perf stat -x, -e task-clock "$@" 2>&1 >/dev/null | awk -F, '/task-clock/ {print $1}'; }
  median() { sort -n "$1" | awk '{a[NR] = $1} END {printf "%.1f", a[int((NR + 1) / 2)]}'; }
  for i in $(seq "$ALT"); do
    for k in 1 2; do
      bin=$([ $k = 1 ] && echo "$B/shakelab" || echo "$REF")
      one_ms "$bin" --help >> "$T/alt_h$k"
      # shellcheck disable=SC2086
      one_ms "$bin" $PAIR >> "$T/alt_p$k"
      # shellcheck disable=SC2086
      one_ms "$bin" $PAIR --no-pictures >> "$T/alt_n$k"
    done
    one_ms /bin/true >> "$T/alt_t"
  done
  echo
  echo "### start-up CPU ms, the two builds alternating run by run (medians of $ALT)"
  echo "| binary | /bin/true | --help | one 128^2 pair piv | same, --no-pictures |"
  echo "|---|---|---|---|---|"
  echo "| $B/shakelab | $(median "$T/alt_t") | $(median "$T/alt_h1") | $(median "$T/alt_p1") | $(median "$T/alt_n1") |"
  echo "| $REF | $(median "$T/alt_t") | $(median "$T/alt_h2") | $(median "$T/alt_p2") | $(median "$T/alt_n2") |"
fi
# Page faults (perf stat, mean of 10): on the development machine (a virtual machine)
# each costs 10-15 us of CPU, and unlike CPU time their count
# does not move with the machine's load, so they compare two builds on a busy machine.
if command -v perf >/dev/null 2>&1 && perf stat -e page-faults true >/dev/null 2>&1; then
  faults() { perf stat -x, -r 10 -e page-faults "$@" 2>&1 >/dev/null | awk -F, '/page-faults/ {printf "%d", $1}'; }
  echo
  echo "### start-up page faults (perf stat, mean of 10)"
  echo "| binary | /bin/true | --help | info a.png | one 128^2 pair piv | same, --no-pictures |"
  echo "|---|---|---|---|---|---|"
  for bin in "$B/shakelab" $REF; do
    # shellcheck disable=SC2086
    echo "| $bin | $(faults /bin/true) | $(faults "$bin" --help) | $(faults "$bin" info "$T/small_a.png") | $(faults "$bin" $PAIR) | $(faults "$bin" $PAIR --no-pictures) |"
  done
fi
[ "${STARTUP_ONLY:-0}" = 1 ] && { echo "load at end: $(uptime | sed 's/.*load average: //')"; exit 0; }

# Twice, alternating builds: on a shared machine one sample can be disturbed.
for round in 1 2; do
  for d in "$B" $R; do
    echo
    echo "### PIV speed (round $round): $d"
    "$d/bench/piv_bench" --speed-only --reps 5
  done
done

echo
echo "### movie: 21 frames 1024x1024 (20 pairs) as PNG frames and as an HDF5 stack, shakelab piv, wall s (best of 2), CPU of that run"
echo "(--threads 2 analyses two pairs at once, one thread each; bench/piv_movie_threads.sh alternates more rounds)"
echo "| input | binary | threads | load before | wall s | pairs/s | CPU s (user + sys) | CPU ms per pair |"
echo "|---|---|---|---|---|---|---|---|"
for input in png h5; do
  src="$T/mov_%04d.png"
  [ "$input" = h5 ] && src="$T/mov.h5"
  for bin in "$B/shakelab" $REF; do
    for th in 1 2; do
      best=999999 cpu=0
      l=$(cut -d' ' -f1 /proc/loadavg)
      for i in 1 2; do
        /usr/bin/time -f "%e %U %S" -o "$T/time" "$bin" piv "$src" -o "$T/m.h5" -q --threads $th >/dev/null 2>&1
        t=$(awk '{printf "%d", $1 * 1000}' "$T/time")
        [ "$t" -lt "$best" ] && best=$t && cpu=$(awk '{printf "%.2f", $2 + $3}' "$T/time")
        rm -f "$T/m.h5"
      done
      echo "| $input | $bin | $th | $l | $(echo $best | awk '{printf "%.2f", $1/1000}') | $(echo $best | awk '{printf "%.1f", 20000/$1}') | $cpu | $(echo "$cpu" | awk '{printf "%.0f", $1 * 50}') |"
    done
  done
done

echo
for d in "$B" $R; do
  echo "### simulator: $d (one thread; rates per CPU second)"
  "$d/bench/sim_bench" --benchmark_min_time=1 \
    --benchmark_filter='BM_ElasticFluid|BM_StudyCase/(wave_gas_F3_G9|leidenfrost_F6_G50|convection_F6_5pc_steel_G50)$' 2>&1 |
    grep -E "^BM_" || true
  echo
done
echo
echo "load at end: $(uptime | sed 's/.*load average: //')"
