#include "common/abstraction/abstraction_choice.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "common/abstraction/abstraction.hpp"
#include "common/abstraction/block_abstraction.hpp"
#include "common/logic/epsilon_labels.hpp"
#include "common/model/gaussian.hpp"
#include "common/core/memory.hpp"
#include "common/core/thread_count.hpp"
#include "common/abstraction/separable_abstraction.hpp"
#include "common/abstraction/snapped_abstraction.hpp"

namespace mlsr {

const char* abstraction_method_name(AbstractionMethod method) {
  switch (method) {
    case AbstractionMethod::exact: return "exact";
    case AbstractionMethod::separable: return "separable";
    case AbstractionMethod::snapped: return "snapped";
    case AbstractionMethod::automatic: return "auto";
    case AbstractionMethod::block: return "block";
  }
  return "?";
}

const char* separable_threshold_name(const SeparableOptions& options) {
  return options.scaled_axis_tolerance ? "scaled" : "tolerance";
}

SeparableOptions problem_separable_options(const Problem& problem) {
  SeparableOptions options;
  options.scaled_axis_tolerance = problem.separable_threshold == SeparableThreshold::scaled;
  return options;
}

AbstractionChoice choose_abstraction_method(AbstractionMethod requested, const LinearModel& model, const Grid& grid,
                                            std::int64_t num_inputs, double tolerance, int value_vectors,
                                            std::int64_t memory_limit_bytes, int stage_groups,
                                            const SeparableOptions& separable_options) {
  AbstractionChoice c;
  c.separable = separable_options;
  const double K = std::max(1, value_vectors);
  const AbstractionSize exact = estimate_abstraction_size(grid, model, num_inputs, tolerance);
  c.exact_work = static_cast<double>(exact.nonzeros_bound) * K;
  const bool separable = is_separable(model) && grid.dim() >= 2;
  const int groups = stage_groups > 0 ? stage_groups : static_cast<int>(num_inputs);
  if (separable)
    c.separable_work = estimate_separable_work(grid, model, num_inputs, groups, tolerance, value_vectors, separable_options);
  // Snapped: the extended grid and kernel lengths follow from the same tail quantile.
  const double t = normal_tail_quantile(std::max(tolerance, 1e-300));
  double extended = 1.0, kernel_terms = 0.0;
  for (int d = 0; d < grid.dim(); ++d) {
    const double h = std::min(std::ceil(t * model.noise_std(d) / grid.widths(d)), 2.0 * grid.cells[static_cast<size_t>(d)] + 2);
    extended *= grid.cells[static_cast<size_t>(d)] + 2 * h;
    kernel_terms += 2 * h + 1;
  }
  c.snapped_work = extended * kernel_terms * K + static_cast<double>(grid.num_cells) * static_cast<double>(num_inputs) * K;
  c.exact_seconds = c.exact_work * exact_seconds_per_multiply_add;
  c.separable_seconds = c.separable_work * separable_seconds_per_multiply_add;
  c.snapped_seconds = c.snapped_work * snapped_seconds_per_multiply_add;
  c.exact_fits = exact.bytes_bound <= memory_limit_bytes;

  char line[320];
  if (requested != AbstractionMethod::automatic) {
    c.method = requested;
    c.reason = std::string("requested in the problem file");
    return c;
  }
  // The tight modes (deviation box [−g/2, g/2]): the cheaper one that applies.
  const bool separable_fits = separable && estimate_separable_bytes(grid, model, num_inputs, tolerance) <= memory_limit_bytes;
  const bool use_separable = separable_fits && (!c.exact_fits || c.separable_seconds < c.exact_seconds);
  const bool any_tight = use_separable || c.exact_fits;
  const double tight_seconds = use_separable ? c.separable_seconds : c.exact_seconds;
  char separable_text[64] = "n/a";
  if (separable)
    std::snprintf(separable_text, sizeof separable_text, "%.3g s%s", c.separable_seconds,
                  separable_options.scaled_axis_tolerance ? " with separable_threshold \"scaled\"" : "");
  if (any_tight && tight_seconds <= auto_sweep_seconds) {
    c.method = use_separable ? AbstractionMethod::separable : AbstractionMethod::exact;
    std::snprintf(line, sizeof line,
                  "auto: %s, %.3g multiply-adds, ~%.3g s per sweep (exact %.3g s%s, separable %s, snapped %.3g s)",
                  abstraction_method_name(c.method), use_separable ? c.separable_work : c.exact_work, tight_seconds,
                  c.exact_seconds, c.exact_fits ? "" : " does not fit", separable_text, c.snapped_seconds);
  } else {
    c.method = AbstractionMethod::snapped;
    std::snprintf(line, sizeof line,
                  "auto: snapped, %.3g multiply-adds, ~%.3g s per sweep (exact %.3g s%s, separable %s; limit %.3g s)",
                  c.snapped_work, c.snapped_seconds, c.exact_seconds, c.exact_fits ? "" : " does not fit",
                  separable_text, auto_sweep_seconds);
  }
  c.reason = line;
  return c;
}

namespace {

// The block mode's estimate, and auto's second look with it (the rule in the header).
void consider_block(AbstractionChoice& c, AbstractionMethod requested, const LinearModel& model, const Grid& grid,
                    const Eigen::MatrixXd& inputs, double tolerance, int value_vectors, std::int64_t memory_limit_bytes,
                    bool allow_block, const std::vector<std::uint8_t>* live) {
  const BlockEstimate e = estimate_block_abstraction(model, grid, inputs, tolerance, value_vectors, live);
  c.blocks = blocks_text(e.blocks);
  bool some_wide = false;
  for (const auto& b : e.blocks) some_wide = some_wide || b.size() >= 2;
  c.block_applies = e.blocks.size() >= 2 && some_wide;
  if (!c.block_applies) return;
  c.block_structure_work = e.work;
  c.block_work = e.expected_work;
  c.block_seconds = c.block_work * block_seconds_per_multiply_add;
  c.block_fits = e.bytes <= memory_limit_bytes;
  char line[400];
  if (requested != AbstractionMethod::automatic) return;
  if (!allow_block) {
    std::snprintf(line, sizeof line, "; block %s ~%.3g s per sweep, not considered (abstraction.auto_block = false)",
                  c.blocks.c_str(), c.block_seconds);
    c.reason += line;
    return;
  }
  const double limit = auto_dp_seconds / static_cast<double>(std::max<std::int64_t>(1, c.expected_sweeps));
  const double tight = c.method == AbstractionMethod::exact ? c.exact_seconds
                       : c.method == AbstractionMethod::separable ? c.separable_seconds : -1.0;
  if (c.block_fits && c.block_seconds <= limit && (tight < 0.0 || c.block_seconds < tight)) {
    c.method = AbstractionMethod::block;
    std::snprintf(line, sizeof line,
                  "auto: block %s, %.3g multiply-adds, ~%.3g s per sweep × %lld expected sweeps (exact %.3g s%s, "
                  "snapped %.3g s)",
                  c.blocks.c_str(), c.block_work, c.block_seconds, static_cast<long long>(c.expected_sweeps),
                  c.exact_seconds, c.exact_fits ? "" : " does not fit", c.snapped_seconds);
    c.reason = line;
  } else {
    std::snprintf(line, sizeof line, "; block %s %.3g s per sweep%s (limit %.3g s for %lld sweeps)", c.blocks.c_str(),
                  c.block_seconds, c.block_fits ? "" : " does not fit", limit, static_cast<long long>(c.expected_sweeps));
    c.reason += line;
  }
}

}  // namespace

AbstractionChoice choose_abstraction_method(AbstractionMethod requested, const LinearModel& model, const Grid& grid,
                                            const Eigen::MatrixXd& inputs, double tolerance, int value_vectors,
                                            std::int64_t memory_limit_bytes, const SeparableOptions& separable,
                                            bool allow_block, std::int64_t expected_sweeps,
                                            const std::vector<std::uint8_t>* live) {
  AbstractionChoice c =
      choose_abstraction_method(requested, model, grid, inputs.rows(), tolerance, value_vectors, memory_limit_bytes,
                                is_separable(model) ? separable_stage_groups(model, inputs) : 0, separable);
  c.expected_sweeps = expected_sweeps > 0 ? expected_sweeps : auto_cyclic_sweeps;
  if (grid.dim() >= 2 && !is_separable(model))
    consider_block(c, requested, model, grid, inputs, tolerance, value_vectors, memory_limit_bytes, allow_block, live);
  return c;
}

std::vector<std::uint8_t> live_cells(const std::vector<Region>& regions, const LinearModel& model, const Grid& grid,
                                     const Dfa& dfa, int threads) {
  std::vector<std::uint8_t> live(static_cast<size_t>(grid.num_cells), 0);
#pragma omp parallel for schedule(static) num_threads(thread_count(threads)) if (grid.num_cells > 65536)
  for (std::int64_t cell = 0; cell < grid.num_cells; ++cell) {
    if (!grid.inside[static_cast<size_t>(cell)]) continue;
    const std::uint32_t letter = letter_at(model.C * grid.center(cell), regions);
    for (int q = 0; q < dfa.num_states && !live[static_cast<size_t>(cell)]; ++q)
      if (dfa.is_active(q) && !dfa.sink[static_cast<size_t>(dfa.next(q, letter))]) live[static_cast<size_t>(cell)] = 1;
  }
  return live;
}

std::int64_t expected_dp_sweeps(const Dfa& dfa) {
  // Longest path among the active states by repeated relaxation; a path longer than the
  // number of active states means a cycle.
  const int Q = dfa.num_states;
  std::vector<int> depth(static_cast<size_t>(Q), 0);
  const int active = dfa.num_active();
  for (int round = 0; round <= active; ++round) {
    bool changed = false;
    for (int q = 0; q < Q; ++q) {
      if (!dfa.is_active(q)) continue;
      for (int letter = 0; letter < dfa.num_letters(); ++letter) {
        const int next = dfa.next(q, static_cast<std::uint32_t>(letter));
        if (!dfa.is_active(next)) continue;
        if (depth[static_cast<size_t>(next)] + 1 > depth[static_cast<size_t>(q)]) {
          depth[static_cast<size_t>(q)] = depth[static_cast<size_t>(next)] + 1;
          changed = true;
        }
      }
    }
    if (!changed) {
      const int chain = *std::max_element(depth.begin(), depth.end()) + 1;
      return 2 * (static_cast<std::int64_t>(chain) + 2);
    }
  }
  return auto_cyclic_sweeps;
}

}  // namespace mlsr
