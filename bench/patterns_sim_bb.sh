#!/usr/bin/env bash
# A bouncing bed at low Gamma from a short simulation, labelled by `shakelab patterns`
# (docs/patterns.md, "Rendered simulations"). Not a CI test: ~1 min of simulation and
# ~30 s of analysis on a loaded 2-core machine.
#   bench/patterns_sim_bb.sh [BUILD_DIR]   (default build/release)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
shakelab="${1:-$root/build/release}/shakelab"
work="${WORK:-$(mktemp -d)}"
# Gamma 2.5 (effective 2.0 for the bi-parabola), F_g = F_s = 1.5, dissipative
# contacts (e_n 0.7, mu 0.5) so that the bed moves as one body: period-1 flights.
set_all=()
for p in glass_glass steel_glass steel_steel wall; do
  set_all+=(--set "collisions.$p.e_n=0.7" --set "collisions.$p.mu=0.5")
done
"$shakelab" simulate "$root/sample_data/scenes/wave_gas.toml" -o "$work/bb.h5" --periods 14 --frames-fps 1000 \
    --set drive.gamma=2.5 "${set_all[@]}" -q
# The last 12 periods (f = 14.4 Hz: 69 frames per period).
"$shakelab" patterns "$work/bb.h5" -o "$work/bb_patterns.h5" --frames 140: -q
echo "patterns_sim_bb.sh: results in $work"
