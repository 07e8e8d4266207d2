// --channel on a real colour recording (issue 13): the ANP granular-gas video
// (../shared/data/anp_granular_gas_rods: 1280x960 RGB JPEG frames of about 200 rods
// of 8 colours on a white box, with human-verified 2-D rod endpoints per camera).
// Dark rods on a bright background are binarised inverted with Otsu's level; a rod
// counts as detected when most points along its tracked axis have a particle pixel
// within kSearchPx. Yellow on white has little luma contrast; in the blue channel
// yellow (low B) is dark on white, so the blue channel finds the yellow rods that the
// grey conversion loses.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "shakelab/vision/binarize.hpp"
#include "shakelab/vision/frame_source.hpp"
#include "test_support.hpp"

namespace sv = shakelab::vision;

namespace {

struct Rod {
  double x1, y1, x2, y2;
};

// Rods seen by camera gp3 in `frame`, from one colour's CSV.
std::vector<Rod> rods(const std::filesystem::path& csv, int frame) {
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);  // header
  std::vector<std::string> names;
  {
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) names.push_back(c);
  }
  const auto col = [&](const std::string& n) {
    for (std::size_t i = 0; i < names.size(); ++i)
      if (names[i] == n) return i;
    ADD_FAILURE() << csv << ": no column " << n;
    return std::size_t{0};
  };
  const std::size_t cx1 = col("x1_gp3"), cy1 = col("y1_gp3"), cx2 = col("x2_gp3"), cy2 = col("y2_gp3"),
                    cf = col("frame"), cs = col("seen_gp3");
  std::vector<Rod> out;
  while (std::getline(in, line)) {
    std::vector<std::string> v;
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) v.push_back(c);
    if (v.size() < names.size() || std::stoi(v[cf]) != frame || std::stod(v[cs]) != 1) continue;
    out.push_back({std::stod(v[cx1]), std::stod(v[cy1]), std::stod(v[cx2]), std::stod(v[cy2])});
  }
  return out;
}

// Tracked endpoints are clicked by hand on rods a few px thick: a particle pixel
// within 3 px of an axis point counts.
constexpr int kSearchPx = 3;
constexpr int kAxisPoints = 9;

double detected_fraction(const sv::Image<std::uint8_t>& mask, const std::vector<Rod>& rs) {
  if (rs.empty()) return 0;
  int found = 0;
  for (const Rod& r : rs) {
    int hits = 0;
    for (int k = 0; k < kAxisPoints; ++k) {
      const double t = (k + 0.5) / kAxisPoints;
      const int x = static_cast<int>(std::lround(r.x1 + t * (r.x2 - r.x1)));
      const int y = static_cast<int>(std::lround(r.y1 + t * (r.y2 - r.y1)));
      bool hit = false;
      for (int dy = -kSearchPx; dy <= kSearchPx && !hit; ++dy)
        for (int dx = -kSearchPx; dx <= kSearchPx && !hit; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if (xx >= 0 && yy >= 0 && xx < mask.width() && yy < mask.height() && mask(xx, yy)) hit = true;
        }
      hits += hit;
    }
    found += 2 * hits > kAxisPoints;
  }
  return static_cast<double>(found) / rs.size();
}

sv::Image<std::uint8_t> binarised(const std::filesystem::path& jpg, const char* channel) {
  sv::SourceOptions so;
  so.channel = sv::parse_channel(channel, "--channel");
  auto src = sv::open_movie(jpg.string(), so);
  sv::Frame f;
  EXPECT_TRUE(src->next(f));
  sv::BinarizeOptions bo;
  bo.invert = true;  // dark rods on a white box
  sv::Image<std::uint8_t> mask;
  sv::binarize(f.pixels.view(), f.bit_depth, bo, mask);
  return mask;
}

}  // namespace

TEST(AnpChannel, BlueChannelFindsTheYellowRodsLumaLoses) {
  const auto root = shakelab::test::shared_data("anp_granular_gas_rods");
  if (root.empty()) GTEST_SKIP() << "../shared/data/anp_granular_gas_rods is absent";
  const auto jpg = root / "images" / "gp3" / "0500.jpg";
  const auto luma = binarised(jpg, "luma"), blue = binarised(jpg, "b");
  std::map<std::string, std::pair<double, double>> rate;
  for (const char* c : {"black", "blue", "brown", "green", "orange", "purple", "red", "yellow"}) {
    const auto rs = rods(root / "csv" / (std::string("rods_df_") + c + ".csv"), 500);
    rate[c] = {detected_fraction(luma, rs), detected_fraction(blue, rs)};
    std::printf("  %-7s %2zu rods: luma %5.1f %%, blue channel %5.1f %%\n", c, rs.size(), 100 * rate[c].first,
                100 * rate[c].second);
  }
  // The claim of issue 13: luma loses most yellow rods (the 3 px search cannot tell a
  // rod's own pixels from a darker neighbour's, so a few count as found), the blue
  // channel finds nearly all; margins of several rods
  // (one rod = 4 %) on each side of what was measured (20 % and 96 %, docs/guide.md).
  EXPECT_LT(rate["yellow"].first, 0.4);
  EXPECT_GT(rate["yellow"].second, 0.85);
  // Dark rods stay dark in any channel.
  EXPECT_GT(rate["black"].first, 0.75);
  EXPECT_GT(rate["black"].second, 0.75);
}
