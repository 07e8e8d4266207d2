#!/usr/bin/env bash
# Regenerates sample_data/synthetic_bed.mkv, the bundled kinematic test movie:
# 512x256 px, 400 frames at 1000 frames/s, d = 4 px, base shaken at f = 27.3 Hz
# with A = 12 px (3 d); a period-2 standing wave on the right half, a gas on the
# left. Lossless FFV1. Known truth, not physics (see docs/guide.md).
#   usage: sample_data/make_synthetic_bed.sh [path/to/shakelab]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
shakelab="${1:-$here/../build/release/shakelab}"
"$shakelab" synth-bed -o "$here/synthetic_bed.mkv" --frames 400 --width 384 --height 192 \
  --diameter-px 4 --fps 1000 --shake-hz 27.3 --amplitude-px 12 --base-row 172 \
  --wave-fraction 0.5 --layers 3 --gas 90 --noise 0 --seed 1 -q
