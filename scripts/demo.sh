#!/usr/bin/env bash
# The main job on the bundled sample data: what README's first Quick start command
# runs. Results (HDF5, CSV, PNG) go to out/demo/.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
bin="$root/build/release/shakelab"
out="$root/out/demo"
mkdir -p "$out"
movie="$root/sample_data/synthetic_bed.mkv"
q=""; [ -t 2 ] || q="-q"

echo "== shakelab info"
"$bin" info "$movie" --fps 1000

echo "== binary pixel images"
"$bin" binarize "$movie" --fps 1000 -o "$out/binary.mkv" $q

echo "== strip-averaged intensity profiles, 1 d and 3 d above the base (d = 5 px, base at row 230)"
for c in 1 3; do
  "$bin" profile "$movie" --fps 1000 --particle-diameter-px 5 --base-y 230 \
    --strip-center-d "$c" --strip-height-d 2 --binarize -o "$out/profile_${c}d.h5" $q
done
"$bin" profile --overlay "$out/profile_1d.h5" "$out/profile_3d.h5" \
  --labels "strip 1 d above base" "strip 3 d above base" -o "$out/profiles_overlay.png"

echo "== done: results in $out"
ls -1 "$out"
