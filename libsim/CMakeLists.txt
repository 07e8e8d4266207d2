# libsim: event-driven simulation (issue 4) and rendering of synthetic frames (issue 5).
# The simulator's sources and the renderer's sources are listed in separate blocks.
