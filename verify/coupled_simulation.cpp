#include "verify/coupled_simulation.hpp"

#include <algorithm>
#include <cmath>

#include "common/core/error.hpp"
#include "verify/maximal_coupling.hpp"

namespace mlsr {

namespace {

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

// u ∈ U = [input_lower, input_upper] (the policy's actuator box)? Clamps u into it and says
// whether it had to.
bool clamp_to_actuator(const PolicyTable& t, std::vector<double>& u) {
  bool clamped = false;
  for (size_t k = 0; k < u.size(); ++k) {
    const auto a = static_cast<Eigen::Index>(k);
    const double v = std::clamp(u[k], t.input_lower(a), t.input_upper(a));
    if (v != u[k]) clamped = true;
    u[k] = v;
  }
  return clamped;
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
  reduction_steps += o.reduction_steps;
  reduction_exits += o.reduction_exits;
  reduction_truncated_exits += o.reduction_truncated_exits;
  reduction_clamped += o.reduction_clamped;
  reduction_max_ratio = std::max(reduction_max_ratio, o.reduction_max_ratio);
  input_violations += o.input_violations;
  inputs_clamped += o.inputs_clamped;
}

CoupledSimulator::CoupledSimulator(const PolicyTable& table) : controller_(table) {
  w_.assign(static_cast<size_t>(controller_.model().p), 0.0);
  z_next_.assign(static_cast<size_t>(controller_.model().n), 0.0);
  u_.assign(static_cast<size_t>(controller_.model().m), 0.0);
  if (table.reduction) {
    reduced_ = std::make_unique<ReducedController>(table);
    const ReducedModel& m = table.reduction->model;
    full_w_ = Eigen::VectorXd::Zero(m.Bw.cols());
    full_nu_ = Eigen::VectorXd::Zero(m.full_dim());
    full_next_ = full_nu_;
  }
}

CoupledSimulator::~CoupledSimulator() = default;

// Membership by the relation's one rule (common/spec/relation.hpp).
static void count_grid_step(const ControllerStep& s, const ErrorSet& set, const PolicyTable& table, int L,
                            ExitCounts& counts) {
  const double eps_i = table.epsilon(s.from_layer), eps_j = table.epsilon(s.switch_layer);
  if (within(set, s.start_distance2, eps_i, s.state_scale)) {
    const auto k = static_cast<size_t>(s.from_layer * L + s.switch_layer);
    ++counts.steps[k];
    const bool exited = !within(set, s.end_distance2, eps_j, s.state_scale);
    if (exited) ++counts.exits[k];
    if (s.coupled) {
      if (exited) ++counts.coupled_exits[k];
      counts.max_coupled_ratio[k] = std::max(counts.max_coupled_ratio[k], std::sqrt(s.end_distance2 / (eps_j * eps_j)));
    }
  }
}

TrajectoryResult CoupledSimulator::run_reduced(const RunStart& start, std::int64_t horizon, RandomEngine& rng,
                                               ExitCounts& counts, TrajectoryRecord* record) {
  ReducedController& c = *reduced_;
  const ReducedModel& m = c.grid_controller().table().reduction->model;
  const ReducedRelation& rel = c.grid_controller().table().reduction->relation;
  const int L = counts.num_layers;
  c.reset(start);
  if (record) {
    *record = TrajectoryRecord{};
    record->dim = c.grid_controller().model().n;
    record_point(*record, c.grid_controller());
  }
  TrajectoryResult result;
  while (c.status() == RunStatus::running && result.steps < horizon) {
    draw_standard_normal({full_w_.data(), static_cast<size_t>(full_w_.size())}, rng);
    full_nu_.noalias() = m.Bw * full_w_;
    full_next_ = m.a;
    full_next_.noalias() += m.A * c.state();
    full_next_.noalias() += m.B * c.applied_input();
    full_next_ += full_nu_;
    const ReducedStep s = c.advance(full_next_, full_nu_, rng);
    ++result.steps;
    count_grid_step(s.grid, c.grid_controller().model().relation, c.grid_controller().table(), L, counts);
    if (s.clamped) ++counts.inputs_clamped;
    if (s.clamped_in_relation) {  // u ∉ U although both relations held (SPEC §12, §15): must not happen
      ++counts.reduction_clamped;
      ++counts.input_violations;
    }
    if (s.grid_related && s.start_related) {
      ++counts.reduction_steps;
      if (!s.end_related) {
        ++counts.reduction_exits;
        if (s.truncation_held) ++counts.reduction_truncated_exits;
      }
      if (s.truncation_held && rel.epsilon > 0.0)
        counts.reduction_max_ratio = std::max(counts.reduction_max_ratio, std::sqrt(s.end_distance2) / rel.epsilon);
    }
    if (record) record_point(*record, c.grid_controller());
  }
  counts.total_steps += result.steps;
  result.outcome = outcome_of(c.status());
  if (record) record->outcome = result.outcome;
  return result;
}

TrajectoryResult CoupledSimulator::run(const RunStart& start, std::int64_t horizon, RandomEngine& rng,
                                       ExitCounts& counts, TrajectoryRecord* record) {
  if (reduced_) return run_reduced(start, horizon, rng, counts, record);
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
    bool clamped = false;
    if (c.has_interface()) {  // the applied input, saturated to U as an actuator would
      c.applied_input(u_.data());
      clamped = clamp_to_actuator(c.table(), u_);
      model.successor_at(c.z(), u_.data(), w_.data(), z_next_.data());
    } else {
      model.successor(c.z(), c.input_index(), w_.data(), z_next_.data());
    }
    const ControllerStep s = c.advance(z_next_.data(), w_.data(), rng);
    ++result.steps;
    count_grid_step(s, model.relation, c.table(), L, counts);
    if (clamped) {
      ++counts.inputs_clamped;
      if (within(model.relation, s.start_distance2, c.table().epsilon(s.from_layer), s.state_scale)) ++counts.input_violations;
    }
    if (record) record_point(*record, c);
  }
  counts.total_steps += result.steps;
  result.outcome = outcome_of(c.status());
  if (record) record->outcome = result.outcome;
  return result;
}

}  // namespace mlsr
