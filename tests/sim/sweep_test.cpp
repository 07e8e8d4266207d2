// Sweep descriptions, grid expansion, bad input, and one task run interrupted and
// continued from its station checkpoint against the same task run in one go.
#include "shakelab/sim/sweep.hpp"

#include <gtest/gtest.h>

#include <fstream>

#include "shakelab/vision/error.hpp"
#include "sweep_fixtures.hpp"
#include "test_support.hpp"

namespace shakelab::sim {
namespace {
namespace fs = std::filesystem;

std::string error_of(const std::string& sweep_toml, const fs::path& dir) {
  const auto path = test::write_sweep(dir, "bad.toml", sweep_toml);
  try {
    expand_sweep(load_sweep(path));
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Sweep, SampleDescriptionExpandsIntoOneUpSweepPerFilling) {
  const SweepSpec s = load_sweep(std::string(SHAKELAB_SOURCE_DIR) + "/sample_data/sweeps/phase_diagram.toml");
  ASSERT_EQ(s.axes.size(), 1u);
  EXPECT_EQ(s.axes[0].key, "F");
  EXPECT_EQ(s.protocol, SweepProtocol::kUp);
  const auto tasks = expand_sweep(s);
  ASSERT_EQ(tasks.size(), s.axes[0].values.size() * s.seeds.size());
  // The study's region: F = 2.5 ... 6 and Gamma = 2 ... 50.
  EXPECT_DOUBLE_EQ(s.axes[0].values.front(), 2.5);
  EXPECT_DOUBLE_EQ(s.axes[0].values.back(), 6.0);
  EXPECT_DOUBLE_EQ(tasks[0].stations.front(), 2.0);
  EXPECT_DOUBLE_EQ(tasks[0].stations.back(), 50.0);
  // F = 2.5 splits into F_g = F_s = 1.25.
  const auto& o = tasks[0].overrides;
  EXPECT_NE(std::find(o.begin(), o.end(), "fill.glass_layers=1.25"), o.end());
  EXPECT_NE(std::find(o.begin(), o.end(), "fill.steel_layers=1.25"), o.end());
  EXPECT_EQ(s.id.size(), 16u);
}

TEST(Sweep, UpDownRunsBothDirectionsWithReversedStationsAndRepeatsGiveSeeds) {
  const auto dir = test::scratch_dir();
  test::write_scene(dir);
  std::string t = test::kTinySweep;
  t.replace(t.find("kind = \"up\""), 11, "kind = \"updown\"");
  t.replace(t.find("seeds = [1]"), 11, "repeats = 2");
  const auto tasks = expand_sweep(load_sweep(test::write_sweep(dir, "ud.toml", t)));
  ASSERT_EQ(tasks.size(), 2u * 2u * 2u);  // 2 fillings x 2 seeds x up/down
  EXPECT_EQ(tasks[0].direction, 1);
  EXPECT_EQ(tasks[1].direction, -1);
  EXPECT_EQ(tasks[1].stations.front(), tasks[0].stations.back());
  EXPECT_EQ(tasks[2].seed, 2);
}

TEST(Sweep, BadInputNamesTheProblem) {
  const auto dir = test::scratch_dir();
  const std::string tiny = test::kTinySweep;
  const auto with = [&](const std::string& from, const std::string& to) {
    std::string t = tiny;
    const auto p = t.find(from);
    EXPECT_NE(p, std::string::npos) << from;
    return t.replace(p, from.size(), to);
  };
  test::write_scene(dir);
  struct Case {
    std::string toml, expect;
  } cases[] = {
      {with("key = \"F\"", "key = \"fill.stel_layers\""), "stel_layers"},
      {with("values = [2.0, 3.0]", "values = []"), "values is empty"},
      {with("stations = [4.0, 8.0]", "stations = [4.0, 80.0]"), "outside the sweep range"},
      {with("stations = [4.0, 8.0]", "stations = [8.0, 4.0]"), "ascending"},
      {with("stations = [4.0, 8.0]", "stations = []"), "at least one Gamma station"},
      {with("values = [2.0, 3.0]", "values = [2.0, 2.0]"), "repeated value"},
      {with("key = \"F\"", "key = \"gamma\""), "inconsistent"},
      {with("[protocol]", "[protocol]\nspeed = 3"), "protocol.speed"},
      {with("record_periods = 10", "record_periods = 0"), "record_periods"},
      {with("values = [2.0, 3.0]", "values = [2.0, -3.0]"), "fill"},
  };
  for (const auto& c : cases) {
    const std::string m = error_of(c.toml, dir);
    EXPECT_NE(m.find(c.expect), std::string::npos) << "expected '" << c.expect << "' in: " << m;
    EXPECT_NE(m.find("bad.toml"), std::string::npos) << m;
  }
}

TEST(Sweep, DirectoryOfAnotherSweepIsRefused) {
  const auto dir = test::scratch_dir();
  test::write_scene(dir);
  const SweepSpec a = load_sweep(test::write_sweep(dir, "a.toml", test::kTinySweep));
  std::string t = test::kTinySweep;
  t.replace(t.find("values = [2.0, 3.0]"), 19, "values = [2.0, 4.0]");
  const SweepSpec b = load_sweep(test::write_sweep(dir, "b.toml", t));
  EXPECT_NE(a.id, b.id);
  prepare_sweep_dir(a, dir / "out");
  EXPECT_NO_THROW(prepare_sweep_dir(a, dir / "out"));  // the same sweep: resumes
  try {
    prepare_sweep_dir(b, dir / "out");
    FAIL() << "another sweep's directory accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("another sweep"), std::string::npos) << e.what();
  }
}

void expect_same(const TaskResult& a, const TaskResult& b) {
  ASSERT_EQ(a.stations.size(), b.stations.size());
  for (std::size_t i = 0; i < a.stations.size(); ++i) {
    const auto &x = a.stations[i], &y = b.stations[i];
    // Same seed, same events: bit-identical measures (not merely close).
    EXPECT_EQ(x.gamma, y.gamma);
    EXPECT_EQ(x.events, y.events) << "station " << i;
    EXPECT_EQ(x.delta_x, y.delta_x);
    EXPECT_EQ(x.delta_z, y.delta_z);
    EXPECT_EQ(x.energy_ratio, y.energy_ratio);
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.label, y.label);
    EXPECT_EQ(x.label_share, y.label_share);
    EXPECT_EQ(x.rolls, y.rolls);
  }
}

TEST(Sweep, StoppedTaskContinuesFromItsStationCheckpointIdentically) {
  const auto dir = test::scratch_dir();
  test::write_scene(dir);
  const SweepSpec s = load_sweep(test::write_sweep(dir, "tiny.toml", test::kTinySweep));
  prepare_sweep_dir(s, dir / "one");
  prepare_sweep_dir(s, dir / "two");
  ASSERT_TRUE(run_sweep_task(dir / "one", 1));
  EXPECT_EQ(task_state(dir / "one", 1), TaskState::kDone);
  const TaskResult whole = read_task_result(task_file(dir / "one", 1));
  ASSERT_TRUE(whole.complete);
  ASSERT_EQ(whole.stations.size(), 2u);
  for (const auto& st : whole.stations) {
    EXPECT_GT(st.events, 0);
    EXPECT_FALSE(st.name.empty());
    EXPECT_TRUE(std::isfinite(st.delta_z));
    EXPECT_GT(st.energy_ratio, 0);
    double share = 0;
    for (double v : st.label_share) share += v;
    EXPECT_NEAR(share, 1.0, 1e-9);  // every column has one label
  }
  // Stop in the second station: the first station's checkpoint stays.
  int periods = 0;
  TaskCallbacks cb;
  cb.stop = [&] { return ++periods > s.transient_periods + s.record_periods + 3; };
  EXPECT_FALSE(run_sweep_task(dir / "two", 1, cb));
  EXPECT_EQ(task_state(dir / "two", 1), TaskState::kInterrupted);
  EXPECT_EQ(read_task_result(task_checkpoint(dir / "two", 1)).stations.size(), 1u);
  ASSERT_TRUE(run_sweep_task(dir / "two", 1));
  EXPECT_FALSE(fs::exists(task_checkpoint(dir / "two", 1)));
  expect_same(whole, read_task_result(task_file(dir / "two", 1)));
  EXPECT_TRUE(test::undocumented_datasets(task_file(dir / "one", 1).string()).empty());
  // The merge of a partly finished sweep lists the missing task.
  const DiagramData d = merge_sweep(dir / "one");
  EXPECT_EQ(d.missing_tasks, std::vector<int>{0});
  EXPECT_EQ(d.points.size(), 2u);
  write_diagram_h5(d, dir / "d.h5", "test");
  EXPECT_TRUE(test::undocumented_datasets((dir / "d.h5").string()).empty());
}

}  // namespace
}  // namespace shakelab::sim
