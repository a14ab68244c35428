#include "verify/coupled_simulation.hpp"

#include <algorithm>
#include <cmath>

#include "common/error.hpp"
#include "verify/maximal_coupling.hpp"

namespace mlsr {

namespace {

constexpr double rounding_margin = 1e-12;  // relative, on squared distances

TrajectoryOutcome outcome_of(RunStatus status) {
  switch (status) {
    case RunStatus::accepted: return TrajectoryOutcome::accepted;
    case RunStatus::sink: return TrajectoryOutcome::sink;
    case RunStatus::left_state_space: return TrajectoryOutcome::left_state_space;
    case RunStatus::no_layer: return TrajectoryOutcome::no_layer;
    case RunStatus::running: break;
  }
  return TrajectoryOutcome::horizon;
}

void record_point(TrajectoryRecord& r, const RefinedController& c) {
  const Eigen::VectorXd x = c.state(), xh = c.abstract_state();
  r.x.insert(r.x.end(), x.data(), x.data() + x.size());
  r.x_hat.insert(r.x_hat.end(), xh.data(), xh.data() + xh.size());
  const bool running = c.status() == RunStatus::running;
  r.layer.push_back(running ? c.layer() : -1);
  r.dfa_state.push_back(c.dfa_state());
}

}  // namespace

const char* trajectory_outcome_name(TrajectoryOutcome outcome) {
  switch (outcome) {
    case TrajectoryOutcome::accepted: return "accepted";
    case TrajectoryOutcome::sink: return "sink";
    case TrajectoryOutcome::left_state_space: return "left_state_space";
    case TrajectoryOutcome::no_layer: return "no_layer";
    case TrajectoryOutcome::horizon: return "horizon";
  }
  return "?";
}

ExitCounts::ExitCounts(int layers)
    : num_layers(layers),
      steps(static_cast<size_t>(layers * layers), 0),
      exits(steps),
      coupled_exits(steps),
      max_coupled_ratio(static_cast<size_t>(layers * layers), 0.0) {}

void ExitCounts::add(const ExitCounts& o) {
  ensure(o.num_layers == num_layers, "ExitCounts::add: different numbers of layers");
  for (size_t k = 0; k < steps.size(); ++k) {
    steps[k] += o.steps[k];
    exits[k] += o.exits[k];
    coupled_exits[k] += o.coupled_exits[k];
    max_coupled_ratio[k] = std::max(max_coupled_ratio[k], o.max_coupled_ratio[k]);
  }
  total_steps += o.total_steps;
}

CoupledSimulator::CoupledSimulator(const PolicyTable& table) : controller_(table) {
  w_.assign(static_cast<size_t>(controller_.model().p), 0.0);
  z_next_.assign(static_cast<size_t>(controller_.model().n), 0.0);
  for (int i = 0; i < table.num_layers(); ++i) epsilon2_.push_back(table.epsilon(i) * table.epsilon(i));
}

TrajectoryResult CoupledSimulator::run(const RunStart& start, std::int64_t horizon, RandomEngine& rng,
                                       ExitCounts& counts, TrajectoryRecord* record) {
  RefinedController& c = controller_;
  const GridModel& model = c.model();
  const int L = counts.num_layers;
  c.reset(start);
  if (record) {
    *record = TrajectoryRecord{};
    record->dim = model.n;
    record_point(*record, c);
  }
  TrajectoryResult result;
  while (c.status() == RunStatus::running && result.steps < horizon) {
    draw_standard_normal(w_, rng);
    model.successor(c.z(), c.input_index(), w_.data(), z_next_.data());
    const ControllerStep s = c.advance(z_next_.data(), w_.data(), rng);
    ++result.steps;
    const double eps_i2 = epsilon2_[static_cast<size_t>(s.from_layer)];
    const double eps_j2 = epsilon2_[static_cast<size_t>(s.switch_layer)];
    if (s.start_distance2 <= eps_i2 * (1.0 + rounding_margin)) {
      const auto k = static_cast<size_t>(s.from_layer * L + s.switch_layer);
      ++counts.steps[k];
      const bool exited = s.end_distance2 > eps_j2 * (1.0 + rounding_margin);
      if (exited) ++counts.exits[k];
      if (s.coupled) {
        if (exited) ++counts.coupled_exits[k];
        counts.max_coupled_ratio[k] = std::max(counts.max_coupled_ratio[k], std::sqrt(s.end_distance2 / eps_j2));
      }
    }
    if (record) record_point(*record, c);
  }
  counts.total_steps += result.steps;
  result.outcome = outcome_of(c.status());
  if (record) record->outcome = result.outcome;
  return result;
}

}  // namespace mlsr
