#!/usr/bin/env bash
# Labelled granular cases for `shakelab symmetry` (issue 16): real simulations of
# the sample scenes, rendered and analysed, each compared with the truth from its
# own particles (the tool prints the agreement). Not a CI test: ~1-2 min per case on
# one core of a quiet machine. Results: docs/symmetry.md, "Labelled cases".
#
# Usage: bench/symmetry_labelled_cases.sh [BUILD_DIR] [WORK_DIR]
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build/release}"
work="${2:-$(mktemp -d)}"
shakelab="$build/shakelab"
mkdir -p "$work"
scene="$root/sample_data/scenes/wave_gas.toml"
dissipative=(--set collisions.glass_glass.e_n=0.7 --set collisions.glass_glass.mu=0.5
             --set collisions.steel_glass.e_n=0.7 --set collisions.steel_glass.mu=0.5
             --set collisions.steel_steel.e_n=0.7 --set collisions.steel_steel.mu=0.5
             --set collisions.wall.e_n=0.7 --set collisions.wall.mu=0.5)

case_run() {  # NAME SETTLE_PERIODS ARGS...: settle, then 12 periods of 1000 frames/s snapshots
  local name="$1" settle="$2"; shift 2
  local run="$work/$name.h5"
  "$shakelab" simulate "$scene" -o "$work/${name}_settle.h5" --periods "$settle" -q "$@"
  "$shakelab" simulate "$scene" -o "$run" --resume "$work/${name}_settle.ckpt.h5" \
      --periods "$((settle + 12))" --frames-fps 1000 -q "$@"
  echo "== $name"
  "$shakelab" symmetry "$run" --column-d 1 -o "$work/${name}_sym.h5" -q
}

# Bouncing beds: Gamma = 3.5, F_g = F_s = 2.5, 3, 3.65 (the issue's cases).
for F in 2.5 3 3.65; do
  case_run "bounce_F$F" 800 --set drive.gamma=3.5 --set drive.match=acceleration \
      --set fill.glass_layers="$F" --set fill.steel_layers="$F"
done
# The sample wave-plus-gas scene as it is (Gamma = 9, F = 1.5): gas beside a wave.
case_run wave_gas 400
echo "bench/symmetry_labelled_cases.sh: done (files in $work)"
