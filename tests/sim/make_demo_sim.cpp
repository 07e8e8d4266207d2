// make_demo_sim OUT.h5 [frames] [fps] [height_d] [bed_rows] [gas]: writes a hand-made
// simulation file (make_sim_file.hpp's kinematic bed-plus-gas state, not physics) in
// the contract layout, for the docs' pictures and for trying the renderer before the
// simulator is available. Not part of the test suite.
#include <cstdio>
#include <cstdlib>
#include <exception>

#include "make_sim_file.hpp"

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: make_demo_sim OUT.h5 [frames=200] [fps=1000] [height_d=40] [bed_rows=6] [gas=150]\n");
    return 2;
  }
  shakelab::test::BedSpec b;
  b.box.frames = argc > 2 ? std::atoi(argv[2]) : 200;
  b.box.fps = argc > 3 ? std::atof(argv[3]) : 1000.0;
  b.box.height_d = argc > 4 ? std::atof(argv[4]) : 40.0;
  b.bed_rows = argc > 5 ? std::atoi(argv[5]) : 6;
  b.gas = argc > 6 ? std::atoi(argv[6]) : 150;
  b.box.shake_hz = 27.3;
  try {
    const auto data = shakelab::test::make_bed_data(b);
    shakelab::test::write_sim_file(argv[1], b.box, data);
    std::fprintf(stderr, "make_demo_sim: %zu particles, %d frames at %g frames/s -> %s\n", data.species.size(),
                 b.box.frames, b.box.fps, argv[1]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "make_demo_sim: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
