#!/bin/sh
# Start-up CPU time and page faults of three variants run by run in turns (issue 14,
# docs/benchmarks.md "Start-up (session 8)"):
#   bench/startup_alternate.sh [BUILD_DIR] REFERENCE_BUILD_DIR [ROUNDS]
# the reference build's shakelab, this build's, and this build's with
# SHAKELAB_NO_HUGEPAGES=1 (its heap in 4 KiB pages, as before session 8), each round
# running /bin/true, `--help`, a one-pair 128^2 PNG `piv --threads 1` and the same
# with `--no-pictures` under `perf stat -e task-clock,page-faults`. Prints the medians
# of ROUNDS (default 40) rounds. On a shared machine the load moves by the minute;
# alternating puts the variants under the same load. Needs perf. About 2-3 minutes.
set -eu
B=${1:-build/release}
R=${2:?reference build directory}
N=${3:-40}
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
"$B/shakelab" piv-synth -o "$T/small" --width 128 --height 128 --flow uniform >/dev/null
P="piv $T/small_a.png $T/small_b.png -o $T/p.h5 -q --threads 1"
one() {
  tag=$1
  shift
  perf stat -x, -e task-clock,page-faults "$@" 2>&1 >/dev/null |
    awk -F, '/task-clock/ {c = $1} /page-faults/ {f = $1} END {print c, f}' >> "$T/$tag"
}
echo "start $(date -u '+%Y-%m-%d %H:%M UTC'), load $(uptime | sed 's/.*load average: //')"
for i in $(seq "$N"); do
  one t /bin/true
  for k in r n o; do
    case $k in
      r) bin=$R/shakelab; e=0 ;;
      n) bin=$B/shakelab; e=0 ;;
      *) bin=$B/shakelab; e=1 ;;
    esac
    SHAKELAB_NO_HUGEPAGES=$e one "h$k" "$bin" --help
    # shellcheck disable=SC2086
    SHAKELAB_NO_HUGEPAGES=$e one "p$k" "$bin" $P
    # shellcheck disable=SC2086
    SHAKELAB_NO_HUGEPAGES=$e one "q$k" "$bin" $P --no-pictures
  done
done
echo "end $(date -u '+%H:%M UTC'), load $(uptime | sed 's/.*load average: //')"
med() { sort -n -k"$2" "$T/$1" | awk -v c="$2" '{a[NR] = $c} END {printf "%.1f", a[int((NR + 1) / 2)]}'; }
echo
echo "medians of $N rounds: CPU ms (task-clock) and page faults"
echo "| variant | /bin/true | --help | one pair | --no-pictures | faults --help | faults one pair | faults --no-pictures |"
echo "|---|---|---|---|---|---|---|---|"
for k in r n o; do
  case $k in
    r) name="reference $R" ;;
    n) name="this build $B" ;;
    *) name="this build, SHAKELAB_NO_HUGEPAGES=1" ;;
  esac
  echo "| $name | $(med t 1) | $(med "h$k" 1) | $(med "p$k" 1) | $(med "q$k" 1) | $(med "h$k" 2) | $(med "p$k" 2) | $(med "q$k" 2) |"
done
