#!/usr/bin/env bash
# Compares the HDF5 outputs of two runs (e.g. out/demo of two builds) dataset by
# dataset with h5diff (apt-get install hdf5-tools), and reports datasets whose values
# differ. Attributes are compared by h5diff too; provenance (command_line,
# created_utc, paths) and wall_clock_s differ by nature.
#   scripts/compare_h5_outputs.sh OLD_DIR NEW_DIR [TOLERANCE]
set -euo pipefail
a=$1; b=$2; tol=${3:-}
for f in $(cd "$a" && ls *.h5); do
  echo "== $f"
  for d in $(h5ls -r "$a/$f" | awk '$2=="Dataset" {print $1}'); do
    n=$(h5diff -v ${tol:+-d $tol} "$a/$f" "$b/$f" "$d" "$d" 2>&1 |
        awk '/^dataset:/ {on=1; next} /^attribute:/ {on=0} on && /differences found/ {print $1; exit}' || true)
    if [ "${n:-0}" != "0" ]; then echo "   $d: $n values differ"; fi
  done
done
