// tuned_problem_text. See tuned_problem.hpp.
#include "synth/search/tuned_problem.hpp"

#include <sstream>
#include <string>

#include <toml++/toml.h>

#include "synth/search/search_text.hpp"

namespace mlsr {
namespace {

toml::array to_toml(const Eigen::VectorXd& v) {
  toml::array a;
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v(i));
  return a;
}

toml::array to_toml(const Eigen::MatrixXd& m) {
  toml::array rows;
  for (Eigen::Index r = 0; r < m.rows(); ++r) rows.push_back(to_toml(Eigen::VectorXd(m.row(r).transpose())));
  return rows;
}

}  // namespace

std::string tuned_problem_text(const Problem& input, const LayerSearchResult& result) {
  toml::table root = toml::parse(input.source_text, input.source_path);
  root.erase("layers_auto");
  toml::array layers;
  for (const LayerSpec& l : result.problem.layers) {
    toml::table t;
    t.insert("epsilon", l.epsilon);
    if (l.cover) {
      toml::table cover;
      cover.insert("lower", to_toml(l.cover->lower));
      cover.insert("upper", to_toml(l.cover->upper));
      t.insert("cover", cover);
    }
    layers.push_back(t);
  }
  root.insert_or_assign("layers", layers);
  if (!root.contains("similarity")) root.insert("similarity", toml::table{});
  // The relation every candidate used: D for an ellipsoid; a computed box's w (shape, feedback,
  // margin and K are the input's own keys, kept as they are).
  if (result.problem.similarity_shape == RelationShape::ellipsoid)
    root["similarity"].as_table()->insert_or_assign("D", to_toml(result.D));
  else if (result.box_computed)
    root["similarity"].as_table()->insert_or_assign("box", to_toml(result.box));
  if (!root.contains("abstraction")) root.insert("abstraction", toml::table{});
  root["abstraction"].as_table()->insert_or_assign("method", std::string(abstraction_method_name(result.problem.abstraction_method)));
  if (result.problem.max_iterations != input.max_iterations) {
    if (!root.contains("synthesis")) root.insert("synthesis", toml::table{});
    root["synthesis"].as_table()->insert_or_assign("max_iterations", result.problem.max_iterations);
  }
  if (result.gain_fixed) {  // the optimised ellipsoid's gain, fixed once: stated as given
    root["interface"].as_table()->insert_or_assign("feedback", std::string("given"));
    root["interface"].as_table()->insert_or_assign("K", to_toml(result.K));
  }
  if (result.problem.reduction && result.problem.reduction->cover_epsilon)
    root["reduction"].as_table()->insert_or_assign("cover_epsilon", *result.problem.reduction->cover_epsilon);
  std::ostringstream out;
  out << "# Written by `mlsr tune` from " << input.source_path << ": the layers chosen by [layers_auto]\n"
      << "# (objective " << result.objective_name << ", " << result.configurations.size()
      << " configurations evaluated in " << layer_search::format(result.seconds) << " s). `mlsr synth` on this file\n"
      << "# reproduces the bound without the search.\n";
  out << toml::toml_formatter(root, toml::toml_formatter::default_flags & ~toml::format_flags::allow_literal_strings);
  out << "\n";
  return out.str();
}

}  // namespace mlsr
