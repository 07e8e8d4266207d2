# The values of the first DATA block of `h5dump -d DATASET -y -w 0 FILE`, one per line (the
# dataset's own values, not those of its attributes, whose DATA blocks follow). Used by
# bench/relabel_cases.sh and bench/label_windows.sh.
/DATA \{/ && !done { on = 1; next }
on && /\}/ { on = 0; done = 1 }
on { n = split($0, v, ","); for (i = 1; i <= n; i++) { gsub(/ /, "", v[i]); if (v[i] != "") print v[i] } }
