#!/bin/sh
# Judges a fidelity run (issue 10) with the product's own tools, as experiments are judged:
#   bench/fidelity_frames.sh OUTDIR NAME SCENE PERIODS [--set K=V ...]
# resumes OUTDIR/NAME.ckpt.h5 (the end state written by bench/fidelity_runs.sh with the same
# SCENE, PERIODS and --set) for FRAME_PERIODS (default 12) more periods with snapshots at FPS
# (default 1000) frames/s, then runs `shakelab symmetry` and `shakelab patterns` on that
# simulation file (rendered on the fly: docs/rendering.md). Summaries go to OUTDIR/NAME.judge.txt.
# Not CI. Build first: cmake --build --preset release --target shakelab
set -e
out=$1; name=$2; scene=$3; periods=$4; shift 4
root=$(cd "$(dirname "$0")/.." && pwd)
sl="$root/build/release/shakelab"
fp=${FRAME_PERIODS:-12}; fps=${FPS:-1000}
end=$((periods + fp))
{
  echo "# $(date -u +%FT%TZ) shakelab simulate $scene --resume $name.ckpt.h5 --periods $end --frames-fps $fps $*"
  /usr/bin/time -f "# simulate wall %e s, cpu %U s" nice -n 10 "$sl" simulate "$root/$scene" -o "$out/$name.frames.h5" \
    --resume "$out/$name.ckpt.h5" --periods "$end" --frames-fps "$fps" "$@" 2>&1 | tail -n 3
  echo "# shakelab symmetry $name.frames.h5 --column-d 1 -o $name.sym.h5"
  /usr/bin/time -f "# symmetry wall %e s, cpu %U s" nice -n 10 "$sl" symmetry "$out/$name.frames.h5" --column-d 1 \
    -o "$out/$name.sym.h5" 2>&1
  echo "# shakelab patterns $name.frames.h5 -o $name.patterns.h5"
  /usr/bin/time -f "# patterns wall %e s, cpu %U s" nice -n 10 "$sl" patterns "$out/$name.frames.h5" \
    -o "$out/$name.patterns.h5" 2>&1
} > "$out/$name.judge.txt"
cat "$out/$name.judge.txt"
