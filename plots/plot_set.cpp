#include "plots/plot_set.hpp"

#include "common/core/error.hpp"
#include "plots/bound_chart.hpp"
#include "plots/heatmap_chart.hpp"
#include "plots/steps_chart.hpp"
#include "plots/switching_chart.hpp"
#include "plots/tradeoff_chart.hpp"
#include "plots/verification_chart.hpp"

namespace mlsr::plots {

std::vector<Figure> make_figures(const PlotInputs& in, std::vector<std::string>* skipped) {
  if (in.policies.empty()) throw Error("plot: no policy given");
  auto skip = [&](const std::string& why) {
    if (skipped) skipped->push_back(why);
  };
  std::vector<Figure> figures;
  std::vector<const PolicyTable*> one_d;
  for (const PolicyTable* p : in.policies)
    if (p->state_dim() == 1) one_d.push_back(p);
  if (!one_d.empty()) figures.push_back(bound_chart(one_d));

  auto measurements_of = [&](const PolicyTable* p) -> const VerificationData* {
    for (const VerificationData* v : in.verifications)
      if (v->problem_name == p->problem_name) return v;
    if (p == in.policies.front() && !in.verifications.empty()) {
      bool matched = false;
      for (const VerificationData* v : in.verifications)
        for (const PolicyTable* q : in.policies) matched = matched || v->problem_name == q->problem_name;
      if (!matched) return in.verifications.front();
    }
    return nullptr;
  };
  for (const PolicyTable* p : in.policies) {
    const int n = p->state_dim();
    if (n == 1 || n == 2) figures.push_back(switching_chart(*p));
    else skip("switching_" + p->problem_name + ": " + std::to_string(n) + "-D state space (only 1-D and 2-D are drawn)");
    if (n == 2) {
      figures.push_back(bound_map(*p, measurements_of(p)));
      figures.push_back(policy_map(*p));
    } else if (n > 2) {
      skip("bound_map_" + p->problem_name + ": " + std::to_string(n) + "-D state space");
    }
  }
  if (in.sweep) {
    const PolicyTable* most = in.policies.front();
    for (const PolicyTable* p : in.policies)
      if (p->num_layers() >= most->num_layers()) most = p;
    figures.push_back(tradeoff_chart(*in.sweep, most));
  } else {
    skip("tradeoff: no sweep given (--sweep)");
  }
  for (const VerificationData* v : in.verifications) {
    Figure f = verification_chart(*v);
    if (in.verifications.size() > 1) {
      f.name += "_" + v->problem_name;
      for (auto& t : f.data) t.file.insert(t.file.size() - 4, "_" + v->problem_name);
      f.script = verification_chart_script(*v, "_" + v->problem_name);
    }
    figures.push_back(std::move(f));
    const std::string suffix = in.verifications.size() > 1 ? "_" + v->problem_name : "";
    if (auto steps = steps_chart(*v, suffix)) figures.push_back(std::move(*steps));
    else skip("steps_to_accept" + suffix + ": no accepted run measured (or a VERIFY.h5 from before the steps were recorded)");
  }
  if (in.verifications.empty()) skip("verification: no measurements given (--verify)");
  return figures;
}

std::vector<RenderedFigure> draw_figures(const std::vector<Figure>& figures, const std::string& dir,
                                         const RenderOptions& options) {
  std::vector<RenderedFigure> out;
  for (const Figure& f : figures) out.push_back(render_figure(f, dir, options));
  return out;
}

}  // namespace mlsr::plots
