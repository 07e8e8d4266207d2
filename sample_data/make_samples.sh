#!/usr/bin/env bash
# Regenerates the sample movies in sample_data/ from the simulator's scenes:
#   wave_gas.mkv     wave-plus-gas state, F_g = F_s = 1.5 layers, Gamma ~ 9 (f = 27.3 Hz)
#   leidenfrost.mkv  Leidenfrost state, F = 6 layers, Gamma ~ 50 (f = 64.4 Hz)
# each a few drive periods at the camera rate of 1000 frames/s, 512 px across the cell,, rendered with
# `shakelab render` as lossless FFV1 (no sensor noise, so they compress to a few MB),
# plus the camera sidecar (*_camera.txt: px per diameter, base row) that the
# analysis commands need, and a thin copy of the simulation file (*.h5: only the
# rendered frames' positions, itself a simulation file that renders the same movie).
#
# Usage: sample_data/make_samples.sh [BUILD_DIR]   (default build/release)
# Environment: PERIODS (simulated drive periods, default 40), WORK (scratch directory for the full simulation
# files, default a temporary directory; they are ~100 MB each and not kept).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/.." && pwd)"
build="${1:-$root/build/release}"
shakelab="$build/shakelab"
[[ -x "$shakelab" ]] || { echo "make_samples.sh: no shakelab binary at $shakelab (build first)" >&2; exit 1; }
periods="${PERIODS:-40}"
fps=1000
work="${WORK:-$(mktemp -d)}"
mkdir -p "$work"

sample() {  # sample NAME SCENE SHAKE_HZ MOVIE_PERIODS THIN_PERIODS HEIGHT_PX
  local name="$1" scene="$2" shake_hz="$3" keep="$4" thin="$5" height="$6"
  local run="$work/$name.h5"
  "$shakelab" simulate "$scene" -o "$run" --periods "$periods" --frames-fps "$fps" -q
  # The movie: the last MOVIE_PERIODS periods (the state has developed by then),
  # 512 px across the cell (about 5 px per diameter), no sensor noise: lossless FFV1
  # of clean frames compresses to ~30 kB per frame (dense beds do not compress well).
  local total first thin_first
  total="$("$shakelab" info "$run" | awk '/^frames:/ {print $2}')"
  first="$(awk -v t="$total" -v k="$keep" -v f="$fps" -v hz="$shake_hz" \
           'BEGIN { n = int(k * f / hz + 0.5); s = t - n; if (s < 0) s = 0; print s }')"
  thin_first="$(awk -v t="$total" -v k="$thin" -v f="$fps" -v hz="$shake_hz" \
           'BEGIN { n = int(k * f / hz + 0.5); s = t - n; if (s < 0) s = 0; print s }')"
  "$shakelab" render "$run" -o "$here/$name.mkv" --frames "$first:" --render-noise 0 \
      --render-width 512 --render-height "$height" -q
  # The thin simulation file: only the last THIN_PERIODS periods' positions (a
  # simulation file itself, which the analysis commands render on the fly).
  "$shakelab" render "$run" -o "$work/${name}_thin_check.mkv" --frames "$thin_first:" --render-noise 0 \
      --render-width 512 --render-height "$height" --no-sidecar -q --thin-copy "$here/$name.h5"
  ls -l "$here/$name.mkv" "$here/$name.h5"
}

sample wave_gas "$here/scenes/wave_gas.toml" 27.3 2 1 200
sample leidenfrost "$here/scenes/leidenfrost.toml" 64.4 4 1 0
echo "make_samples.sh: done (full simulation files in $work)"
