// shakelab: one command-line program, one subcommand per task. Each subcommand
// lives in its own cmd_*.cpp and registers itself in common.hpp's list.
#include <CLI/CLI.hpp>
#include <cstdio>

#include "cli_names.hpp"
#include "common.hpp"
#include "shakelab/vision/error.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/tools/interrupt.hpp"

int main(int argc, char** argv) {
  using namespace shakelab;
  tools::set_command_line(argc, argv);
  CLI::App app{"shakelab: high-speed video analysis and event-driven simulation of vibrated "
               "granular matter.\nRun 'shakelab COMMAND --help' for the options of a command.",
               "shakelab"};
  app.set_version_flag("--version", std::string("shakelab ") + vision::shakelab_version());
  app.require_subcommand(1);
  app.fallthrough(false);
  tools::add_info_command(app);
  tools::add_base_command(app);
  tools::add_binarize_command(app);
  tools::add_profile_command(app);
  tools::add_synth_bed_command(app);
  tools::add_symmetry_command(app);
  tools::add_patterns_command(app);
  tools::add_piv_command(app);
  tools::add_piv_synth_command(app);
  tools::add_piv_eval_command(app);
  // libsim commands
  tools::add_simulate_command(app);
  tools::add_segregation_command(app);
  // renderer commands (issue 5)
  tools::add_render_command(app);
  tools::add_compare_command(app);
  // parameter sweeps (issue 12)
  tools::add_sweep_command(app);
  tools::add_phase_diagram_command(app);
  tools::install_interrupt_handler();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const Interrupted&) {
    std::fprintf(stderr, "shakelab: interrupted; partial results kept as *.partial where noted\n");
    return 130;
  } catch (const Error& e) {
    // Library messages name option fields; the user typed flags (cli_names.hpp).
    std::fprintf(stderr, "shakelab: error: %s\n", tools::to_cli_terms(e.what()).c_str());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "shakelab: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
