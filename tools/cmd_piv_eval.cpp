// shakelab piv-eval FIELD.h5 TRUTH.h5: error statistics of a PIV result against
// the exact field written by piv-synth.
#include <cstdio>
#include <fstream>

#include "common.hpp"
#include "shakelab/piv/evaluate.hpp"
#include "shakelab/piv/field_io.hpp"

namespace shakelab::tools {
namespace {

struct EvalOpts {
  std::string field, truth;
  double border_px = 16;
  std::int64_t pair = -1;
  bool csv = false;
};

void run_eval(const EvalOpts& o) {
  if (o.border_px < 0) throw Error("--border-px: expected >= 0 px");
  const auto truth = piv::read_field(o.truth, 0);
  vision::H5Reader tr(o.truth);
  const int w = tr.has_attr("/piv", "width_px") ? static_cast<int>(tr.attr_int("/piv", "width_px"))
                                                : static_cast<int>(truth.x_px.back() + truth.x_px.front());
  const int h = tr.has_attr("/piv", "height_px") ? static_cast<int>(tr.attr_int("/piv", "height_px"))
                                                 : static_cast<int>(truth.y_px.back() + truth.y_px.front());
  const std::int64_t pairs = piv::field_pairs(o.field);
  const std::int64_t first = o.pair >= 0 ? o.pair : 0, last = o.pair >= 0 ? o.pair + 1 : pairs;
  if (o.pair >= pairs) throw Error("--pair " + std::to_string(o.pair) + ": '" + o.field + "' has " + std::to_string(pairs) + " pairs");
  if (o.csv) std::printf("pair,compared,valid,bias_u_px,bias_v_px,rms_u_px,rms_v_px,rms_px,max_px,fraction_over_0.5px\n");
  else
    std::printf("# %s vs %s, border %.1f px; errors in px (x right, y down)\n# pair compared valid  bias_u   bias_v   rms_u   rms_v   rms     max    >0.5px\n",
                o.field.c_str(), o.truth.c_str(), o.border_px);
  for (std::int64_t p = first; p < last; ++p) {
    const auto f = piv::read_field(o.field, p);
    const auto e = piv::compare_to_field(f, truth, w, h, o.border_px);
    if (e.compared == 0) throw Error("no vectors of '" + o.field + "' lie inside the border of " + std::to_string(o.border_px) + " px");
    std::printf(o.csv ? "%lld,%zu,%zu,%.5f,%.5f,%.5f,%.5f,%.5f,%.4f,%.4f\n"
                      : "%6lld %8zu %5zu %8.4f %8.4f %7.4f %7.4f %7.4f %6.3f %7.4f\n",
                static_cast<long long>(p), e.compared, e.valid, e.bias_u, e.bias_v, e.rms_u, e.rms_v, e.rms, e.max_error,
                e.fraction_bad);
  }
}

}  // namespace

void add_piv_eval_command(CLI::App& app) {
  auto o = std::make_shared<EvalOpts>();
  auto* cmd = app.add_subcommand("piv-eval",
                                 "Errors of a PIV field against the truth from piv-synth: bias, RMS (per component and\n"
                                 "of the error vector), largest error and fraction of vectors off by more than 0.5 px");
  cmd->add_option("FIELD", o->field, "PIV result (.h5 from shakelab piv)")->required()->check(CLI::ExistingFile);
  cmd->add_option("TRUTH", o->truth, "Truth (NAME_truth.h5 from shakelab piv-synth)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--border-px", o->border_px, "Exclude window centres closer than this to an image edge, px")
      ->capture_default_str();
  cmd->add_option("--pair", o->pair, "Only this pair (default: every pair)");
  cmd->add_flag("--csv", o->csv, "Machine-readable CSV on stdout");
  cmd->callback([o] { run_eval(*o); });
}

}  // namespace shakelab::tools
