#!/usr/bin/env bash
# The main job on the bundled sample data: what README's first Quick start command
# runs. Every result (HDF5, CSV, PNG, movies) goes to out/demo/.
#   1. recorded-movie analysis: binary images, strip profiles, PIV, temporal symmetry, base and pattern labels
#   2. simulation: a short run of the wave-plus-gas scene, analysed straight from the
#      simulation file with the same commands, and shown side by side with a movie.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
bin="$root/build/release/shakelab"
data="$root/sample_data"
out="$root/out/demo"
rm -rf "$out"
mkdir -p "$out"
q=""; [ -t 2 ] || q="-q"
step() { printf '\n== %s\n' "$*"; }

# Rendered wave+gas movie: 4.96 px per diameter, base at row 165.12 (see
# sample_data/wave_gas_camera.txt), 1000 frames/s, f = 27.3 Hz.
movie="$data/wave_gas.mkv"
step "info: $movie"
"$bin" info "$movie" --fps 1000

step "binary pixel images"
"$bin" binarize "$movie" --fps 1000 --background 20 -o "$out/wave_gas_binary.mkv" $q

step "strip-averaged profiles 1 d and 4 d above the base"
for c in 1 4; do
  "$bin" profile "$movie" --fps 1000 --particle-diameter-px 4.96 --base-y 165 \
    --strip-center-d "$c" --strip-height-d 2 -o "$out/profile_${c}d.h5" $q
done
"$bin" profile --overlay "$out/profile_1d.h5" "$out/profile_4d.h5" \
  --labels "strip 1 d above base" "strip 4 d above base" -o "$out/profiles_overlay.png"

step "PIV, 64 -> 32 -> 16 px windows, 50 % overlap, consecutive frames 1 ms apart; automatic mask (base plate, walls, static)"
"$bin" piv "$movie" --fps 1000 --frames 0:20 --particle-diameter-px 4.96 --particle-diameter-mm 1 \
  --shake-hz 27.3 --derived vorticity,speed --mask auto -o "$out/piv.h5" $q

step "temporal symmetry of the synthetic bed (11 periods; period-2 wave beside a gas)"
"$bin" symmetry "$data/synthetic_bed.mkv" --fps 1000 --shake-hz 27.3 --particle-diameter-px 4 \
  --column-d 2 -o "$out/symmetry_synthetic_bed.h5" $q

step "the drive measured from the base plate, and the pattern labels, of the synthetic bed"
"$bin" base "$data/synthetic_bed.mkv" --fps 1000 -o "$out/base_synthetic_bed.h5" $q
"$bin" patterns "$data/synthetic_bed.mkv" --fps 1000 --shake-hz 27.3 --particle-diameter-px 4 --follow-base \
  -o "$out/patterns_synthetic_bed.h5" $q

step "simulate 12 periods of the wave+gas scene (F_g = F_s = 1.5, Gamma = 9), camera at 1000 frames/s"
echo "(12 periods is a demo: the two species take ~250 periods to segregate into the wave+gas state)"
"$bin" simulate "$data/scenes/wave_gas.toml" --periods 12 --frames-fps 1000 -o "$out/wave_gas_run.h5" $q
"$bin" segregation "$out/wave_gas_run.h5" --plot "$out/segregation.png"

step "the same analysis straight from the simulation file (frames rendered on the fly)"
# Rendered with the sample movie's camera (512 x 200 px: 4.96 px/d, base at row 165).
"$bin" profile "$out/wave_gas_run.h5" --render-width 512 --render-height 200 --particle-diameter-px 4.96 \
  --base-y 165 --strip-center-d 1 --strip-height-d 2 -o "$out/sim_profile.h5" $q
"$bin" symmetry "$out/wave_gas_run.h5" --render-width 512 --render-height 200 --particle-diameter-px 4.96 \
  --column-d 2 -o "$out/sim_symmetry.h5" $q

step "side by side: the rendered sample movie beside the simulation, aligned in drive phase"
"$bin" compare "$movie" "$data/wave_gas.h5" --fps 1000 --overlay profile piv -o "$out/side_by_side.mkv" $q

printf '\n== done: results in %s\n' "$out"
ls -1 "$out"
