#!/bin/sh
# `shakelab patterns` on K 12-period frame windows of one run, S periods apart (docs/fidelity.md
# section 20): how often a label, a roll count or an LS share comes out, rather than one draw.
# Not CI.
#   bench/label_windows.sh OUTDIR NAME SCENE CHECKPOINT START K S [--set K=V ...]
# From CHECKPOINT (written at period START by `shakelab simulate` or the probe, same scene and
# --set), for k = 1..K: simulate on to START + k S (checkpoint OUTDIR/NAME_wK.ckpt.h5), then
# 12 periods of frames at FPS (default 2000) from there and `patterns` on them. Prints one line
# per window: period, `patterns`' run name, LS columns / columns, rolls. Build first:
#   cmake --build --preset release --target shakelab
set -e
if [ $# -lt 7 ]; then
  echo "usage: bench/label_windows.sh OUTDIR NAME SCENE CHECKPOINT START K S [--set K=V ...]" >&2; exit 2
fi
here=$(cd "$(dirname "$0")" && pwd)
out=$1; name=$2; scene=$3; ckpt=$4; start=$5; k_max=$6; step=$7; shift 7
bin=${SHAKELAB:-$here/../build/release/shakelab}
mkdir -p "$out"
prev=$ckpt
k=1
while [ "$k" -le "$k_max" ]; do
  p=$((start + k * step))
  leg="$out/${name}_w$k"
  nice -n 10 "$bin" simulate "$scene" -o "$leg.h5" --resume "$prev" --periods "$p" "$@" > "$leg.log" 2>&1
  nice -n 10 "$bin" simulate "$scene" -o "$leg.frames.h5" --resume "$leg.ckpt.h5" --periods $((p + 12)) \
    --frames-fps "${FPS:-2000}" "$@" >> "$leg.log" 2>&1
  run=$("$bin" patterns "$leg.frames.h5" -o "$leg.patterns.h5" 2> "$leg.patterns.err")
  ls=$(h5dump -d /patterns/label -y -w 0 "$leg.patterns.h5" |
    mawk -f "$here/h5_values.awk" | mawk '{ n++; if ($1 == 4) ls++ } END { printf "%d/%d", ls, n }')
  rolls=$(h5ls "$leg.patterns.h5/patterns/rolls/x_px" | sed -n 's/.*{\([0-9]*\)}.*/\1/p')
  printf '%s\t%s\tLS %s\trolls %s\n' "$p" "$(printf '%s' "$run" | cut -d: -f1)" "$ls" "$rolls"
  rm -f "$leg.frames.h5" "$leg.frames.ckpt.h5"  # the frames are large; the checkpoint stays
  prev="$leg.ckpt.h5"
  k=$((k + 1))
done
