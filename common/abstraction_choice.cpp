#include "common/abstraction_choice.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "common/abstraction.hpp"
#include "common/gaussian.hpp"
#include "common/memory.hpp"
#include "common/separable_abstraction.hpp"
#include "common/snapped_abstraction.hpp"

namespace mlsr {

const char* abstraction_method_name(AbstractionMethod method) {
  switch (method) {
    case AbstractionMethod::exact: return "exact";
    case AbstractionMethod::separable: return "separable";
    case AbstractionMethod::snapped: return "snapped";
    case AbstractionMethod::automatic: return "auto";
  }
  return "?";
}

AbstractionChoice choose_abstraction_method(AbstractionMethod requested, const LinearModel& model, const Grid& grid,
                                            std::int64_t num_inputs, double tolerance, int value_vectors,
                                            std::int64_t memory_limit_bytes) {
  AbstractionChoice c;
  const double K = std::max(1, value_vectors);
  const AbstractionSize exact = estimate_abstraction_size(grid, model, num_inputs, tolerance);
  c.exact_work = static_cast<double>(exact.nonzeros_bound) * K;
  double sum_factors = 0.0;
  for (std::int64_t f : exact.max_factors) sum_factors += static_cast<double>(f);
  const bool separable = is_separable(model);
  if (separable) c.separable_work = static_cast<double>(num_inputs) * static_cast<double>(grid.num_cells) * sum_factors * K;
  // Snapped: the extended grid and kernel lengths follow from the same tail quantile.
  const double t = normal_tail_quantile(std::max(tolerance, 1e-300));
  double extended = 1.0, kernel_terms = 0.0;
  for (int d = 0; d < grid.dim(); ++d) {
    const double h = std::min(std::ceil(t * model.noise_std(d) / grid.widths(d)), 2.0 * grid.cells[static_cast<size_t>(d)] + 2);
    extended *= grid.cells[static_cast<size_t>(d)] + 2 * h;
    kernel_terms += 2 * h + 1;
  }
  c.snapped_work = extended * kernel_terms * K + static_cast<double>(grid.num_cells) * static_cast<double>(num_inputs) * K;

  char line[256];
  if (requested != AbstractionMethod::automatic) {
    c.method = requested;
    c.reason = std::string("requested in the problem file");
    return c;
  }
  const bool exact_fits = exact.bytes_bound <= memory_limit_bytes;
  // Separable runs by whole-array passes (less cache-friendly per entry): it must halve the work.
  const bool use_separable = separable && (!exact_fits || 2.0 * c.separable_work <= c.exact_work);
  const double best_work = use_separable ? c.separable_work : (exact_fits ? c.exact_work : INFINITY);
  if (best_work <= auto_work_limit) {
    c.method = use_separable ? AbstractionMethod::separable : AbstractionMethod::exact;
    std::snprintf(line, sizeof line, "auto: %s, %.3g multiply-adds per sweep (exact %.3g%s, snapped %.3g)",
                  abstraction_method_name(c.method), best_work, c.exact_work, exact_fits ? "" : " does not fit",
                  c.snapped_work);
  } else {
    c.method = AbstractionMethod::snapped;
    char separable_text[32] = "n/a";
    if (separable) std::snprintf(separable_text, sizeof separable_text, "%.3g", c.separable_work);
    std::snprintf(line, sizeof line,
                  "auto: snapped, %.3g multiply-adds per sweep (exact %.3g%s, separable %s; limit %.3g)",
                  c.snapped_work, c.exact_work, exact_fits ? "" : " does not fit", separable_text, auto_work_limit);
  }
  c.reason = line;
  return c;
}

}  // namespace mlsr
