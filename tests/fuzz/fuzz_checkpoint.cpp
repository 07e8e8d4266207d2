// libFuzzer target: the checkpoint and simulation-file readers on arbitrary bytes
// (written to a scratch file, as HDF5 reads files). Bad files must end in
// shakelab::Error.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <fstream>
#include <string>

#include "shakelab/sim/run.hpp"
#include "shakelab/sim/scene.hpp"
#include "shakelab/sim/sim_file.hpp"
#include "shakelab/vision/error.hpp"

namespace {
const char* kScene =
    "[box]\nlength_d = 12\n[fill]\nglass_layers = 1.0\nsteel_layers = 1.0\nsettle_s = 0.005\n[run]\nperiods = 2\n";
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string path = "/tmp/shakelab_fuzz_ckpt_" + std::to_string(getpid()) + ".h5";
  {
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  try {
    std::string canonical;
    const shakelab::sim::Scene scene = shakelab::sim::parse_scene(kScene, "fuzz.toml", {}, &canonical);
    auto runner = shakelab::sim::Runner::resume(path, scene, canonical);
    (void)runner;
  } catch (const shakelab::Error&) {
  }
  try {
    if (shakelab::sim::is_simulation_file(path)) {
      shakelab::sim::SimFile f(path);
      (void)f;
    }
  } catch (const shakelab::Error&) {
  }
  return 0;
}
