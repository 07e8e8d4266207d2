#!/usr/bin/env bash
# Labelled granular cases for `shakelab symmetry` (issue 16): real simulations of
# the sample wave-plus-gas scene, rendered and analysed over their last 12 drive
# periods, each compared with the truth from its own particles (the tool prints
# the agreement). Not a CI test: minutes per case. Results: docs/symmetry.md,
# "Labelled cases".
#
# Usage: bench/symmetry_labelled_cases.sh [BUILD_DIR] [WORK_DIR]
# The simulation files (snapshots of the whole run at 1000 frames/s, 0.1-3 GB each)
# stay in WORK_DIR.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build/release}"
work="${2:-$(mktemp -d)}"
shakelab="$build/shakelab"
mkdir -p "$work"
scene="$root/sample_data/scenes/wave_gas.toml"

case_run() {  # NAME PERIODS ARGS...: simulate PERIODS periods, analyse the last 12
  local name="$1" periods="$2"; shift 2
  local run="$work/$name.h5"
  [[ -f "$run" ]] || "$shakelab" simulate "$scene" -o "$run" --periods "$periods" --frames-fps 1000 -q "$@"
  local total hz first
  total="$("$shakelab" info "$run" | awk '/^frames:/ {print $2}')"
  hz="$(h5dump -a /sim/shake_hz "$run" | awk '/\(0\)/ {print $2}')"
  first="$(awk -v t="$total" -v hz="$hz" 'BEGIN { n = int(12 * 1000 / hz + 0.5); print t - n }')"
  echo "== $name ($*): frames $first:$total of $run"
  "$shakelab" symmetry "$run" --frames "$first:" --column-d 1 -o "$work/${name}_sym.h5" -q
}

# A bouncing bed: Gamma = 3.5 (matched in acceleration), F_g = F_s = 2.5 (one of
# the issue's three cases), 812 periods.
case_run bounce_F2.5 812 --set drive.gamma=3.5 --set drive.match=acceleration \
    --set fill.glass_layers=2.5 --set fill.steel_layers=2.5
# A bouncing bed at lower acceleration: Gamma = 2.5, F_g = F_s = 2.5, 212 periods.
case_run bounce_G2.5_F2.5 212 --set drive.gamma=2.5 --set drive.match=acceleration \
    --set fill.glass_layers=2.5 --set fill.steel_layers=2.5
# A gas: the sample scene's drive (Gamma = 9) with F_g = F_s = 0.5, 212 periods.
case_run gas_F0.5 212 --set fill.glass_layers=0.5 --set fill.steel_layers=0.5
# The sample scene as it is (Gamma = 9, F_g = F_s = 1.5), 212 periods.
case_run wave_gas 212
echo "bench/symmetry_labelled_cases.sh: done (files in $work)"
