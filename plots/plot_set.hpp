// Which figures `mlsr plot` and `mlsr run` draw for a set of policies (and,
// optionally, the verifier's measurements and an ε–δ sweep), and drawing them.
//
//   bounds                   1-D policies: all of them in one chart (bound_chart.hpp)
//   switching_<name>         per 1-D/2-D policy (switching_chart.hpp)
//   bound_map_<name>, policy_map_<name>   per 2-D policy (heatmap_chart.hpp)
//   tradeoff                 when a sweep is given (tradeoff_chart.hpp)
//   verification[_<name>]    per measurement set given (verification_chart.hpp)
//   steps_to_accept[_<name>] per measurement set with accepted runs (steps_chart.hpp)
//
// make_figures only computes (no gnuplot); draw_figures renders them into a
// directory (gnuplot_driver.hpp) and throws Error when gnuplot is missing.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "common/files/policy_table.hpp"
#include "plots/figure.hpp"
#include "plots/gnuplot_driver.hpp"
#include "plots/sweep_data.hpp"
#include "plots/verification_data.hpp"

namespace mlsr::plots {

struct PlotInputs {
  std::vector<const PolicyTable*> policies;  // ≥ 1
  // Measurements, each matched to the policy with its problem name (else the first policy).
  // One gives "verification", several give "verification_<name>".
  std::vector<const VerificationData*> verifications;
  const std::vector<SweepRow>* sweep = nullptr;
};

std::vector<Figure> make_figures(const PlotInputs& inputs, std::vector<std::string>* skipped = nullptr);
std::vector<RenderedFigure> draw_figures(const std::vector<Figure>& figures, const std::string& dir,
                                         const RenderOptions& options = {});

}  // namespace mlsr::plots
