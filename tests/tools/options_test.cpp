// Table-driven over the option definitions themselves (issue 15): every numeric
// option of every subcommand, as registered with CLI11 in build_app, refuses inf,
// nan and absurd magnitudes with a short message naming the option, before any
// command runs. A new option cannot be forgotten: the table is the app.
#include <gtest/gtest.h>

#include <regex>

#include "app.hpp"
#include "guard.hpp"

namespace shakelab::tools {
namespace {

struct Stop {};  // thrown after parsing: no command runs in these tests

bool numeric(const CLI::Option* o) {
  const std::string t = o->get_type_name();
  return o->get_expected_min() > 0 &&
         (t.find("FLOAT") != std::string::npos || t.find("INT") != std::string::npos ||
          t.find("NUMBER") != std::string::npos);
}

struct Target {
  std::string command, flag;
};

std::vector<Target> numeric_options() {
  CLI::App app;
  AppFlags flags;
  build_app(app, flags);
  std::vector<Target> out;
  const auto walk = [&](CLI::App* a, const std::string& cmd, auto& self) -> void {
    for (CLI::Option* o : a->get_options([](const CLI::Option*) { return true; }))
      if (numeric(o) && o->nonpositional()) out.push_back({cmd, o->get_name()});
    for (CLI::App* g : a->get_subcommands([](CLI::App* s) { return s->get_name().empty(); })) self(g, cmd, self);
  };
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) walk(sub, sub->get_name(), walk);
  return out;
}

TEST(OptionTable, EveryNumericOptionRefusesNonFiniteAndHugeValues) {
  const auto targets = numeric_options();
  // shakelab has well over 100 numeric options; a much smaller count means the
  // walk above lost the subcommands or option groups.
  ASSERT_GT(targets.size(), 100u);
  const std::regex long_number("[0-9]{20,}");
  int checked = 0;
  for (const auto& t : targets) {
    for (const std::string value : {"inf", "-inf", "nan", "1e300", "-1e300", "1e16"}) {
      CLI::App app;
      AppFlags flags;
      build_app(app, flags);
      bool ran = false;
      // Stop before any command runs, whatever happens in parsing.
      app.parse_complete_callback([&ran] {
        ran = true;
        throw Stop{};
      });
      std::vector<std::string> args{value, t.flag, t.command};  // CLI11 takes them in reverse
      std::string message;
      try {
        app.parse(args);
      } catch (const CLI::ParseError& e) {
        message = e.what();
      } catch (const Stop&) {
      }
      EXPECT_FALSE(ran) << t.command << " " << t.flag << " " << value << " was accepted";
      EXPECT_NE(message.find(t.flag), std::string::npos) << t.command << " " << t.flag << " " << value << ": " << message;
      EXPECT_LT(message.size(), 300u) << message;
      EXPECT_FALSE(std::regex_search(message, long_number)) << message;
      ++checked;
    }
  }
  EXPECT_EQ(checked, static_cast<int>(targets.size()) * 6);
}

TEST(OptionTable, OrdinaryValuesPassTheGenericGuard) {
  // The guard must not refuse sensible numbers (per-option rules live in validate()).
  for (const std::string value : {"0", "-1", "2.5", "1e6", "12345678"}) {
    CLI::App app;
    AppFlags flags;
    build_app(app, flags);
    bool ran = false;
    app.parse_complete_callback([&ran] {
      ran = true;
      throw Stop{};
    });
    std::vector<std::string> args{value, "--u", "x", "-o", "piv-synth"};  // --u: a displacement of either sign
    try {
      app.parse(args);
    } catch (const CLI::ParseError& e) {
      ADD_FAILURE() << value << ": " << e.what();
    } catch (const Stop&) {
    }
    EXPECT_TRUE(ran) << value;
  }
}

}  // namespace
}  // namespace shakelab::tools
