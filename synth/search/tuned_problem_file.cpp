#include "synth/search/tuned_problem_file.hpp"


#include "common/core/error.hpp"
#include "common/files/text_file.hpp"

namespace mlsr {
namespace {

bool same_box(const std::optional<Box>& a, const std::optional<Box>& b) {
  if (a.has_value() != b.has_value()) return false;
  return !a || (a->lower == b->lower && a->upper == b->upper);
}

void check_round_trip(const std::string& text, const std::string& path, const LayerSearchResult& r) {
  const Problem back = parse_problem(text, path);
  // The relation: D for an ellipsoid; for a box no D, and the computed w when it was written.
  const bool relation = back.similarity_shape == r.problem.similarity_shape &&
                        back.interface.feedback == r.problem.interface.feedback &&
                        (back.similarity_shape == RelationShape::box
                             ? !back.D && (!r.box_computed || (back.similarity_box && *back.similarity_box == r.box))
                             : back.D && *back.D == r.D);
  bool same = back.layers.size() == r.problem.layers.size() && relation &&
              back.abstraction_method == r.problem.abstraction_method && !back.layers_auto &&
              back.max_iterations == r.problem.max_iterations;
  for (size_t i = 0; same && i < back.layers.size(); ++i)
    same = back.layers[i].epsilon == r.problem.layers[i].epsilon && same_box(back.layers[i].cover, r.problem.layers[i].cover);
  if (!same) throw Error("mlsr tune: the written problem does not read back as the chosen layers", ErrorKind::internal);
}

}  // namespace

void write_tuned_problem(const std::string& path, const LayerSearchResult& r) {
  const std::string& text = r.problem.source_text;
  check_round_trip(text, path, r);
  write_text_file(path, text);
}

}  // namespace mlsr
