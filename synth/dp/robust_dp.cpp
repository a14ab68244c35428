// The DP's entry points (robust_dp.hpp): one run of the solver (synth/dp/dp_run.hpp) on the
// kernel of the abstraction given.
#include "synth/dp/robust_dp.hpp"

#include "synth/dp/active_components.hpp"
#include "synth/dp/dp_run.hpp"
#include "synth/dp/slot_layout.hpp"

namespace mlsr {

bool policy_steps_can_run(const Dfa& dfa, const RobustDpSettings& settings) {
  std::vector<int> active_states, active_index;
  index_active_states(dfa, active_states, active_index);
  return settings.policy_steps && !active_states.empty() && dp::has_active_cycle(dfa, active_states, active_index) &&
         (settings.policy_margin != 0.0 || settings.tolerance >= dp::min_policy_tolerance);
}

namespace {

RobustDpResult run_dp(const dp::DpKernel& kernel, std::int64_t num_cells, int num_inputs, const Dfa& dfa,
                      const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                      const LayerStructure& layers, const RobustDpSettings& settings,
                      const FixedPolicy* fixed = nullptr) {
  dp::DpRun run(kernel, num_cells, num_inputs, dfa, successors, delta, layers, settings, fixed);
  return run.run();
}

}  // namespace

RobustDpResult robust_dynamic_program(const Abstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors,
                                      const Eigen::MatrixXd& delta, const LayerStructure& layers,
                                      const RobustDpSettings& settings) {
  return run_dp(dp::ExactKernel{&abstraction, settings.gauss_seidel}, abstraction.num_cells(), abstraction.num_inputs(),
                dfa, successors, delta, layers, settings);
}

RobustDpResult robust_dynamic_program(const SeparableAbstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors,
                                      const Eigen::MatrixXd& delta, const LayerStructure& layers,
                                      const RobustDpSettings& settings) {
  return run_dp(&abstraction, abstraction.num_cells, abstraction.num_inputs(), dfa, successors, delta, layers,
                settings);
}

RobustDpResult robust_dynamic_program(const BlockAbstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors,
                                      const Eigen::MatrixXd& delta, const LayerStructure& layers,
                                      const RobustDpSettings& settings) {
  return run_dp(&abstraction, abstraction.num_cells, abstraction.num_inputs(), dfa, successors, delta, layers,
                settings);
}

RobustDpResult robust_dynamic_program(const SnappedAbstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors,
                                      const Eigen::MatrixXd& delta, const LayerStructure& layers,
                                      const RobustDpSettings& settings) {
  return run_dp(&abstraction, abstraction.num_cells, abstraction.num_inputs(), dfa, successors, delta, layers,
                settings);
}

RobustDpResult evaluate_robust_policy(const Abstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                                      const LayerStructure& layers, const RobustDpSettings& settings,
                                      const FixedPolicy& policy) {
  return run_dp(dp::ExactKernel{&abstraction, settings.gauss_seidel}, abstraction.num_cells(), abstraction.num_inputs(),
                dfa, successors, delta, layers, settings, &policy);
}

RobustDpResult evaluate_robust_policy(const SeparableAbstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                                      const LayerStructure& layers, const RobustDpSettings& settings,
                                      const FixedPolicy& policy) {
  return run_dp(&abstraction, abstraction.num_cells, abstraction.num_inputs(), dfa, successors, delta, layers,
                settings, &policy);
}

RobustDpResult evaluate_robust_policy(const BlockAbstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                                      const LayerStructure& layers, const RobustDpSettings& settings,
                                      const FixedPolicy& policy) {
  return run_dp(&abstraction, abstraction.num_cells, abstraction.num_inputs(), dfa, successors, delta, layers,
                settings, &policy);
}

RobustDpResult evaluate_robust_policy(const SnappedAbstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                                      const LayerStructure& layers, const RobustDpSettings& settings,
                                      const FixedPolicy& policy) {
  return run_dp(&abstraction, abstraction.num_cells, abstraction.num_inputs(), dfa, successors, delta, layers,
                settings, &policy);
}

}  // namespace mlsr
