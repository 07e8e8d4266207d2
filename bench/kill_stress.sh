#!/bin/bash
# kill -9 `shakelab piv` at random moments and read every streamed dataset of the
# partial it leaves (docs/formats.md, "Crash safety"). Counts partials that do not
# read whole (a damaged chunk), partials whose streamed datasets differ in length,
# and partials that hold fill values (NaN, frame -1) where a record was never written.
#
#   bench/kill_stress.sh [BUILD_DIR] [RUNS]      (defaults: build/release 100)
#
# Needs h5dump/h5ls (Debian's hdf5-tools). SHAKELAB_FLUSH_S=0 flushes after every
# pair, so a kill often lands inside a flush. A 64 x 64 px random-dot movie of 4 000
# frames (piv-synth) runs ~2 s; the kill comes after 50-1000 ms.
set -u
BUILD=${1:-build/release}; RUNS=${2:-100}
CLI=$(realpath "$BUILD/shakelab")
W=$(mktemp -d /tmp/kill_stress.XXXXXX); trap 'rm -rf "$W"' EXIT
"$CLI" piv-synth -o "$W/m" --width 64 --height 64 --frames 4000 --u 2 --v 0 --h5 "$W/long.h5" > /dev/null 2>&1
rm -f "$W"/m_*.png
sets="-d /piv/u -d /piv/v -d /piv/flag -d /piv/peak_ratio -d /piv/vorticity -d /piv/speed -d /piv/frame_a -d /piv/frame_b"
bad=0; ok=0; uneven=0; fill=0; maxdiff=0; none=0
for i in $(seq 1 "$RUNS"); do
  rm -f "$W"/v*.h5
  SHAKELAB_FLUSH_S=0 "$CLI" piv "$W/long.h5" -o "$W/v.h5" -q --no-pictures --derived vorticity,speed &
  pid=$!
  sleep "0.$(printf '%03d' $((RANDOM % 950 + 50)))"
  kill -9 $pid 2> /dev/null; wait $pid 2> /dev/null
  if [ ! -f "$W/v.partial.h5" ]; then none=$((none + 1)); continue; fi
  # shellcheck disable=SC2086
  if ! h5dump $sets "$W/v.partial.h5" > "$W/dump.txt" 2> /dev/null; then
    bad=$((bad + 1)); continue
  fi
  ok=$((ok + 1))
  n=$(h5ls "$W/v.partial.h5/piv" | grep '/Inf' | sed -E 's/.*\{([0-9]+)\/Inf.*/\1/' | sort -n | uniq)
  if [ "$(echo "$n" | wc -l)" -gt 1 ]; then
    uneven=$((uneven + 1)); d=$(( $(echo "$n" | tail -1) - $(echo "$n" | head -1) ))
    [ $d -gt $maxdiff ] && maxdiff=$d
  fi
  grep -q -i -E 'nan|(^|[ ,])-1(,|$)' "$W/dump.txt" && fill=$((fill + 1))
done
echo "kill_stress: $RUNS kills: $ok read whole, $bad unreadable (damaged chunk), $none left no partial;"\
     "$uneven with datasets of unequal length (largest difference $maxdiff records), $fill holding fill values"
