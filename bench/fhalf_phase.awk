# f/2 phase along x from a `shakelab symmetry` output: for each column of a {frames, nc} dataset
# (e.g. /symmetry/signals/bed_com_height_px) the sign of its f/2 Fourier component relative to the
# strongest column (+/-), "." where the f/2 amplitude is below 20 % of the strongest. A standing
# wave changes sign at its nodes; a flat period-2 bed keeps one sign.
# usage: h5dump -d /symmetry/signals/bed_com_height_px -y SYM.h5 | mawk -v nc=100 -v f=HZ -v fps=FPS -f bench/fhalf_phase.awk
/DATA \{/ { on = 1; next } /^ *\}/ { on = 0 }
on { gsub(/,/, " "); n = split($0, a, " "); for (q = 1; q <= n; ++q) { j = idx % nc; i = int(idx / nc); v[i, j] = a[q]; s[j] += a[q]; ++idx } }
END { pi = 3.141592653589793; k = int(idx / nc);
  for (j = 0; j < nc; ++j) { m = s[j] / k; re = 0; im = 0;
    for (i = 0; i < k; ++i) { ph = pi * f * i / fps; re += (v[i, j] - m) * cos(ph); im -= (v[i, j] - m) * sin(ph) }
    amp[j] = sqrt(re * re + im * im); ang[j] = atan2(im, re) }
  b = 0; for (j = 0; j < nc; ++j) if (amp[j] > amp[b]) b = j;
  out = ""; for (j = 0; j < nc; ++j) { c = cos(ang[j] - ang[b]); out = out (amp[j] < 0.2 * amp[b] ? "." : (c > 0 ? "+" : "-")) }
  print out }
