#include "synth/dp/layer_structure.hpp"

#include <sstream>

#include "common/core/error.hpp"

namespace mlsr {

LayerStructure make_layer_structure(const Problem& problem, const LinearModel& model, const Grid& grid,
                                    const Dfa& dfa) {
  LayerStructure s;
  s.num_layers = problem.num_layers();
  s.switching = problem.switching_mode;
  const auto N = static_cast<size_t>(grid.num_cells);
  const Eigen::MatrixXd centers = grid.centers();
  for (int i = 0; i < s.num_layers; ++i) {
    const LayerSpec& layer = problem.layers[static_cast<size_t>(i)];
    std::vector<std::uint8_t> cells(N, 0);
    std::int64_t count = 0;
    for (size_t c = 0; c < N; ++c) {
      if (!grid.inside[c]) continue;
      const bool covered = !layer.cover || layer.cover->contains(model.to_state_frame(centers.row(static_cast<Eigen::Index>(c)).transpose()));
      cells[c] = covered;
      count += covered;
    }
    if (count == 0) {
      std::ostringstream m;
      m << "layers[" << i + 1 << "].cover contains no cell centre of the grid; expected a box that contains at least one centre";
      throw Error(m.str());
    }
    std::vector<std::uint8_t> states(static_cast<size_t>(dfa.num_states), 0);
    for (int q = 0; q < dfa.num_states; ++q)
      states[static_cast<size_t>(q)] = dfa.is_active(q) && (layer.dfa_states == LayerDfaStates::all || dfa.has_self_loop(q));
    s.cell_present.push_back(std::move(cells));
    s.state_present.push_back(std::move(states));
  }
  if (s.switching == SwitchingMode::fixed) {
    for (int i = 0; i < s.num_layers; ++i) {
      std::vector<std::int8_t> next(N, -1);
      for (size_t c = 0; c < N; ++c) {
        if (!s.cell_present[static_cast<size_t>(i)][c]) continue;
        const Eigen::VectorXd x = model.to_state_frame(centers.row(static_cast<Eigen::Index>(c)).transpose());
        for (const SwitchingRule& rule : problem.switching_rules) {
          if (rule.from == i && (!rule.region || rule.region->contains(x))) {
            next[c] = static_cast<std::int8_t>(rule.to);
            break;
          }
        }
        if (next[c] < 0) {
          std::ostringstream m;
          m << "switching.rules: no rule applies to layer " << i + 1 << " at the cell centred at x = ["
            << x.transpose() << "]; expected a rule with from = " << i + 1
            << " whose region contains every cell centre where layer " << i + 1 << " exists";
          throw Error(m.str());
        }
      }
      s.fixed_next.push_back(std::move(next));
    }
  }
  return s;
}

}  // namespace mlsr
