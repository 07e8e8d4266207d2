#!/bin/sh
# One line per file of bench/fidelity_column_phi.sh (docs/fidelity.md section 14):
#   bench/fidelity_column_phi_row.sh FILE.frames.h5 ...
# prints, per 10 d column left to right, the time-mean peak phi, the per-frame peak phi
# and the projected coverage estimate. Not CI.
here=$(cd "$(dirname "$0")" && pwd)
for f in "$@"; do
  printf '%s\n' "$f"
  "$here/fidelity_column_phi.sh" "$f" | mawk 'NR > 1 { t = t sprintf("%.2f ", $3); p = p sprintf("%.2f ", $5); q = q sprintf("%.2f ", $6) }
    END { print "  peak_tm " t "\n  peak_fr " p "\n  proj    " q }'
done
