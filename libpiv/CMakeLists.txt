# libpiv: adaptive-correlation PIV (issue 3).
