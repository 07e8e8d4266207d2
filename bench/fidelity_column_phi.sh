#!/bin/sh
# Dense or dilute, by the particles, per 10 d column (docs/fidelity.md section 14): the
# particle counterpart of `shakelab patterns`' gas rule (peak of the time-mean projected
# solid fraction < 0.3), which sees the cell through its whole depth:
#   bench/fidelity_column_phi.sh FILE.frames.h5 [DEPTH_D]
# For each 10 d column, from every snapshot of the file (box frame: heights of centres
# above the base, 1 d slabs, d = 1 mm): the 3D volume fraction phi per slab; printed
#   peak_tm  the peak over height of the time-mean phi profile;
#   peak_fr  the mean over frames of each frame's peak phi (a layer in flight keeps its
#            density here, where the time mean smears it over its flight);
#   proj     the projected coverage patterns would see for peak_tm through DEPTH_D
#            (default 5.5 d), Beer-Lambert for randomly placed spheres,
#            1 - exp(-1.5 phi DEPTH_D) (section 12.1).
# Assumes a 100 d long cell unless LENGTH_D is set. Not CI.
set -e
f=$1; depth=${2:-5.5}; len=${LENGTH_D:-100}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
n=$(h5dump -H -d /sim/species "$f" | grep -o '( [0-9]* )' | head -1 | tr -d '( )')
fr=$(h5dump -H -d /sim/snapshots/time_s "$f" | grep -o '( [0-9]* )' | head -1 | tr -d '( )')
h5dump -d /sim/snapshots/position_m -s "0,0,0" -c "$fr,$n,1" -y -w 0 -o "$tmp/x" "$f" >/dev/null
h5dump -d /sim/snapshots/position_m -s "0,0,2" -c "$fr,$n,1" -y -w 0 -o "$tmp/z" "$f" >/dev/null
h5dump -d /sim/snapshots/box_z_m -y -w 0 -o "$tmp/b" "$f" >/dev/null
for v in x z b; do tr -d ' \n' < "$tmp/$v" | tr ',' '\n' | grep -v '^$' > "$tmp/$v.1"; done
paste "$tmp/x.1" "$tmp/z.1" > "$tmp/xz"
mawk -v N="$n" -v D="$depth" -v L="$len" -v F="$fr" '
FILENAME ~ /b\.1$/ { b[nb++] = $1; next }
{ fr = int(i / N); i++; h = ($2 - b[fr]) / 0.001; c = int($1 / 0.010); k = int(h)
  if (c >= nc0) c = nc0 - 1
  if (k >= 0 && k < 80) { n[fr "," c "," k]++; tm[c "," k]++ } }
BEGIN { nc0 = int(L / 10) }
END {
  v = 0.5236 / (10 * D)   # volume of a sphere / volume of a 10 d x D x 1 d slab
  printf "x0_d x1_d peak_tm at_d peak_fr proj\n"
  for (c = 0; c < nc0; c++) {
    pm = 0; at = 0; pf = 0
    for (k = 0; k < 80; k++) { p = tm[c "," k] * v / F; if (p > pm) { pm = p; at = k } }
    for (q = 0; q < F; q++) { m = 0; for (k = 0; k < 80; k++) { p = n[q "," c "," k] * v; if (p > m) m = p } pf += m }
    printf "%3d %3d  %.3f  %4.1f  %.3f  %.2f\n", 10 * c, 10 * c + 10, pm, at + 0.5, pf / F, 1 - exp(-1.5 * pm * D)
  }
}' "$tmp/b.1" "$tmp/xz"
