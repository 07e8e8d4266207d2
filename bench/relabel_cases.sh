#!/bin/bash
# Re-label finished fidelity cases with one `shakelab` binary and tabulate the Leidenfrost
# measures beside the particles' verdict (docs/fidelity.md section 20). Not CI.
#   bench/relabel_cases.sh SHAKELAB OUTDIR CASE.frames.h5 ...
# For each NAME.frames.h5 (made by bench/fidelity_frames.sh, beside NAME.case.txt or NAME.txt
# from the probe) it runs `SHAKELAB patterns NAME.frames.h5 -o OUTDIR/NAME.patterns.h5` and
# prints one tab-separated line: name, `patterns`' run name, columns, LS columns, the mean
# inversion and floating share over the dense columns, and the probe's Leidenfrost columns
# (the [L.] string of its 10 d columns; '-' where no probe output is found).
set -e
if [ $# -lt 3 ]; then echo "usage: bench/relabel_cases.sh SHAKELAB OUTDIR CASE.frames.h5 ..." >&2; exit 2; fi
here=$(cd "$(dirname "$0")" && pwd)
bin=$1; out=$2; shift 2
mkdir -p "$out"
printf 'case\tname\tcolumns\tLS\tinversion\tfloating\tprobe\n'
for f in "$@"; do
  name=$(basename "$f" .frames.h5)
  dir=$(dirname "$f")
  "$bin" patterns "$f" -o "$out/$name.patterns.h5" > "$out/$name.patterns.txt" 2> "$out/$name.patterns.err" || {
    printf '%s\tFAILED (%s)\n' "$name" "$out/$name.patterns.err"; continue; }
  run=$(head -n 1 "$out/$name.patterns.txt")
  ds() { h5dump -d "/patterns/$1" -y -w 0 "$out/$name.patterns.h5" | mawk -f "$here/h5_values.awk"; }
  stats=$(paste <(ds label) <(ds inversion) <(ds floating) <(ds peak_fraction) 2>/dev/null |
    mawk '{ n++; if ($1 == 4) ls++; if ($4 >= 0.3) { d++; inv += $2; fl += $3 } }
          END { printf "%d\t%d\t%.2f\t%.2f", n, ls, d ? inv / d : 0, d ? fl / d : 0 }')
  probe=-
  for t in "$dir/$name.case.txt" "$dir/$name.txt"; do
    if [ -f "$t" ]; then
      p=$(sed -n 's/^Leidenfrost.*\[\([L.]*\)\].*/\1/p' "$t" | tail -n 1)
      [ -n "$p" ] && { probe=$p; break; }
    fi
  done
  printf '%s\t%s\t%s\t%s\n' "$name" "$run" "$stats" "$probe"
done
