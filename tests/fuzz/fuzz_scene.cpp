// libFuzzer target: the scene parser (TOML text -> sim::Scene). Bad text must end
// in shakelab::Error; any other exception, a crash or a sanitizer report is a bug.
#include <cstddef>
#include <cstdint>
#include <string>

#include "shakelab/sim/scene.hpp"
#include "shakelab/vision/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    std::string canonical;
    const shakelab::sim::Scene s = shakelab::sim::parse_scene(text, "fuzz.toml", {}, &canonical);
    // A scene that parses must also give a valid system (what simulate does next).
    (void)s.system();
    (void)s.n_glass();
  } catch (const shakelab::Error&) {
  }
  return 0;
}
