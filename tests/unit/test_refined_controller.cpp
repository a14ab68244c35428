// The refined controller (verify/refined_controller.hpp, SPEC §8) on a hand-made
// policy table, and the coupled step on the car park with its computed F_ij: when the
// coupling holds, the error stays in R_j on every step.
#include <gtest/gtest.h>

#include <cmath>

#include "common/logic/dfa.hpp"
#include "common/core/error.hpp"
#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "verify/coupled_simulation.hpp"
#include "verify/maximal_coupling.hpp"
#include "verify/refined_controller.hpp"

namespace mlsr::verify_test {

// A hand-made 1-D policy table (also used by test_verifier.cpp):
//   z⁺ = 0.5 z + u + 4.5 + noise·w, y = z, X = [0, 10] in 20 cells of 0.5,
//   Û = {-1, 0, 1}, φ = F goal with goal = [8, 10];
//   layers ε = (0.5, 0.2), D = 1, F_ij = 0 (so γ = 0: always coupled); layer 2 exists
//   on cells 10..19 only. Policy: input 1 (u = 0) everywhere; layer 1 switches to
//   `switch_from_1` (0-based), layer 2 stays. Values: layer 1 0.3, layer 2 0.6 (not a
//   DP result: only the mechanics are tested with it).
PolicyTable make_line_table(double noise = 1.5, int switch_from_1 = 0) {
  PolicyTable t;
  t.mlsr_version = "test";
  t.problem_name = "line";
  t.problem_text = "# hand-made test table";
  auto one = [](double v) { return Eigen::MatrixXd::Constant(1, 1, v); };
  t.A = one(0.5);
  t.B = one(1.0);
  t.C = one(1.0);
  t.Bw = one(noise);
  t.offset = Eigen::VectorXd::Constant(1, 4.5);
  t.noise_std = Eigen::VectorXd::Ones(1);
  t.frame = one(1.0);
  t.state_lower = Eigen::VectorXd::Constant(1, 0.0);
  t.state_upper = Eigen::VectorXd::Constant(1, 10.0);
  t.grid_lower = t.state_lower;
  t.grid_upper = t.state_upper;
  t.widths = Eigen::VectorXd::Constant(1, 0.5);
  const int N = 20;
  t.cells = {N};
  t.inside.assign(N, 1);
  t.centers.resize(N, 1);
  for (int c = 0; c < N; ++c) t.centers(c, 0) = 0.25 + 0.5 * c;
  t.inputs.resize(3, 1);
  t.inputs << -1.0, 0.0, 1.0;
  t.dfa = build_dfa("F goal", {"goal"});
  t.regions = {Region{"goal", Box{Eigen::VectorXd::Constant(1, 8.0), Eigen::VectorXd::Constant(1, 10.0)}}};
  const int L = 2, Q = t.dfa.num_states;
  t.epsilon = Eigen::Vector2d(0.5, 0.2);
  t.set = ErrorSet::ellipsoid(one(1.0));
  t.delta = Eigen::MatrixXd::Zero(L, L);
  t.r = Eigen::MatrixXd::Zero(L, L);
  t.lambda = Eigen::MatrixXd::Constant(L, L, 0.5);
  t.lambda(0, 1) = 0.1;  // λ_ij ≤ (ε_j/ε_i)² = 0.16, as the reader checks (SPEC §5)
  t.F.assign(L * L, Eigen::MatrixXd::Zero(1, 1));
  t.cover.assign(static_cast<size_t>(L * N), 1);
  for (int c = 0; c < 10; ++c) t.cover[static_cast<size_t>(N + c)] = 0;
  t.state_present.assign(static_cast<size_t>(L * Q), 0);
  for (int l = 0; l < L; ++l)
    for (int q = 0; q < Q; ++q) t.state_present[static_cast<size_t>(l * Q + q)] = t.dfa.is_active(q);
  t.value.assign(static_cast<size_t>(L * Q * N), 0.0);
  t.input.assign(t.value.size(), -1);
  t.next_layer.assign(t.value.size(), -1);
  for (int l = 0; l < L; ++l)
    for (int q = 0; q < Q; ++q)
      for (int c = 0; c < N; ++c) {
        const auto k = static_cast<size_t>(t.index(l, q, c));
        if (t.dfa.accepting[static_cast<size_t>(q)]) t.value[k] = 1.0;
        if (!t.present(l, c, q)) continue;
        t.value[k] = l == 0 ? 0.3 : 0.6;
        t.input[k] = 1;
        t.next_layer[k] = l == 0 ? switch_from_1 : 1;
      }
  t.initial_lower_bound.assign(N, 0.0);
  t.initial_layer.assign(N, -1);
  t.initial_dfa_state.assign(N, -1);
  for (int c = 0; c < N; ++c) {
    const InitialDecision d = initial_decision(t, t.centers.row(c).transpose());
    t.initial_lower_bound[static_cast<size_t>(c)] = d.lower_bound;
    t.initial_layer[static_cast<size_t>(c)] = d.layer;
    t.initial_dfa_state[static_cast<size_t>(c)] = d.dfa_state;
  }
  t.verify.samples = 500;
  t.verify.horizon = 100;
  t.verify.seed = 7;
  t.verify.confidence = 0.99;
  return t;
}

namespace {

Eigen::VectorXd at(double v) { return Eigen::VectorXd::Constant(1, v); }

TEST(RefinedController, ResetUsesTheInitialDecision) {
  const PolicyTable t = make_line_table();
  RefinedController c(t);
  EXPECT_EQ(c.reset(at(2.25)), RunStatus::running);
  EXPECT_EQ(c.cell(), 4);
  EXPECT_EQ(c.layer(), 0);  // layer 2 does not exist below 5
  EXPECT_EQ(c.input_index(), 1);
  EXPECT_DOUBLE_EQ(c.input()(0), 0.0);
  EXPECT_DOUBLE_EQ(c.abstract_state()(0), 2.25);
  // At 7.25 both layers exist; layer 2 has the higher value.
  EXPECT_EQ(c.reset(at(7.25)), RunStatus::running);
  EXPECT_EQ(c.layer(), 1);
  // 7.4 is 0.15 from the centre: inside R_2 (0.2) → layer 2; 7.0 is 0.25 away → only R_1.
  EXPECT_EQ(c.reset(at(7.4)), RunStatus::running);
  EXPECT_EQ(c.layer(), 1);
  EXPECT_EQ(c.reset(at(7.0)), RunStatus::running);
  EXPECT_EQ(c.layer(), 0);
  // In the goal already: accepted; outside X: left.
  EXPECT_EQ(c.reset(at(9.0)), RunStatus::accepted);
  EXPECT_EQ(c.reset(at(-1.0)), RunStatus::left_state_space);
  EXPECT_THROW(c.input(), Error);
}

TEST(RefinedController, UpdateRecoversTheNoiseAndTracksTheRealOutput) {
  const PolicyTable t = make_line_table(1.5);
  RefinedController c(t);
  RandomEngine rng(3);
  ASSERT_EQ(c.reset(at(1.25)), RunStatus::running);
  // x⁺ = 0.5·1.25 + 0 + 4.5 + 1.5·w with w = 0.4 → 5.725; γ = 0 → ŵ = w → x̂⁺ = Π(5.725).
  const ControllerStep s = c.update(at(0.5 * 1.25 + 4.5 + 1.5 * 0.4), rng);
  EXPECT_TRUE(s.coupled);
  EXPECT_EQ(s.from_layer, 0);
  EXPECT_EQ(s.switch_layer, 0);
  EXPECT_DOUBLE_EQ(s.gamma_norm, 0.0);
  EXPECT_EQ(c.status(), RunStatus::running);
  EXPECT_EQ(c.cell(), 11);
  EXPECT_NEAR(c.abstract_state()(0), 5.75, 1e-12);
  EXPECT_NEAR(c.state()(0), 5.725, 1e-12);
  EXPECT_NEAR(s.end_distance2, 0.025 * 0.025, 1e-12);
  EXPECT_EQ(c.layer(), 0);  // j = 0: stays in layer 1 even though layer 2 exists here
  // Into the goal by the real output → accepted.
  c.update(at(8.5), rng);
  EXPECT_EQ(c.status(), RunStatus::accepted);
  EXPECT_THROW(c.update(at(8.5), rng), Error);
}

TEST(RefinedController, LeavingXEndsTheRun) {
  const PolicyTable t = make_line_table(1.5);
  RefinedController c(t);
  RandomEngine rng(3);
  ASSERT_EQ(c.reset(at(1.25)), RunStatus::running);
  c.update(at(-0.7), rng);
  EXPECT_EQ(c.status(), RunStatus::left_state_space);
  EXPECT_EQ(c.cell(), -1);
}

TEST(RefinedController, SwitchFallsBackToTheBestPresentLayer) {
  const PolicyTable t = make_line_table(1.5, /*switch_from_1=*/1);
  RefinedController c(t);
  RandomEngine rng(3);
  ASSERT_EQ(c.reset(at(0.25)), RunStatus::running);
  EXPECT_EQ(c.switch_layer(), 1);
  c.update(at(3.0), rng);  // layer 2 is absent at x̂⁺ = 3.25: best k ≤ 2 is layer 1
  ASSERT_EQ(c.status(), RunStatus::running);
  EXPECT_EQ(c.layer(), 0);
  c.update(at(0.5 * 3.0 + 4.5 + 0.3), rng);  // x̂⁺ = 6.25: layer 2 present, higher value
  ASSERT_EQ(c.status(), RunStatus::running);
  EXPECT_EQ(c.layer(), 1);
}

TEST(RefinedController, UpdateNeedsBwOfFullColumnRank) {
  PolicyTable t = make_line_table();
  t.Bw = Eigen::MatrixXd::Constant(1, 2, 1.0);  // n = 1, p = 2
  t.F.assign(4, Eigen::MatrixXd::Zero(2, 1));
  RefinedController c(t);
  RandomEngine rng(1);
  ASSERT_EQ(c.reset(at(1.25)), RunStatus::running);
  EXPECT_THROW(c.update(at(5.0), rng), Error);
  // Simulation mode works: it is handed w.
  const double z_next = 5.0, w[2] = {0.1, 0.2};
  EXPECT_NO_THROW(c.advance(&z_next, w, rng));
}

// On the car park (carpark1d.toml, optimised switching, F_ij from the LMIs): every step
// that starts in R_i with switch s_ij and keeps the coupling ends in R_j.
TEST(CoupledStep, CouplingKeepsTheErrorInRjOnTheCarPark) {
  const Problem problem = load_problem(test::source_path("experiments/carpark1d.toml"));
  const PolicyTable t = make_policy_table(synthesize(problem));
  ASSERT_EQ(t.num_layers(), 2);
  CoupledSimulator sim(t);
  RefinedController& c = sim.controller();
  const GridModel& model = c.model();
  std::int64_t checked[4] = {0, 0, 0, 0}, decoupled = 0;
  double worst = 0.0;
  double w = 0.0, z_next = 0.0;
  for (int run = 0; run < 4000; ++run) {
    RandomEngine rng = stream_engine(11, 0, static_cast<std::uint64_t>(run));
    const double x0 = -9.95 + 0.1 * (run % 200);
    if (c.reset(at(x0)) != RunStatus::running) continue;
    for (int step = 0; step < 200 && c.status() == RunStatus::running; ++step) {
      draw_standard_normal({&w, 1}, rng);
      model.successor(c.z(), c.input_index(), &w, &z_next);
      const ControllerStep s = c.advance(&z_next, &w, rng);
      const double ei = t.epsilon(s.from_layer), ej = t.epsilon(s.switch_layer);
      if (s.start_distance2 > ei * ei) continue;
      if (!s.coupled) {
        ++decoupled;
        continue;
      }
      ++checked[s.from_layer * 2 + s.switch_layer];
      worst = std::max(worst, std::sqrt(s.end_distance2) / ej);
      ASSERT_LE(s.end_distance2, ej * ej * (1.0 + 1e-12))
          << "coupled step " << s.from_layer + 1 << "→" << s.switch_layer + 1 << " left R_j: ‖x_Δ⁺‖_D = "
          << std::sqrt(s.end_distance2) << " > ε_j = " << ej << " (γ = " << s.gamma_norm << ")";
    }
  }
  std::printf("coupled steps checked: 1→1 %lld, 1→2 %lld, 2→1 %lld, 2→2 %lld; decoupled %lld; max ‖x_Δ⁺‖_D/ε_j %.6f\n",
              static_cast<long long>(checked[0]), static_cast<long long>(checked[1]),
              static_cast<long long>(checked[2]), static_cast<long long>(checked[3]),
              static_cast<long long>(decoupled), worst);
  EXPECT_GT(checked[0], 1000);
  EXPECT_GT(checked[1] + checked[3], 1000);  // the second layer is used
  EXPECT_GT(decoupled, 0);                   // δ_12, δ_22 > 0: the coupling does fail sometimes
  EXPECT_GT(worst, 0.5);                     // the check is not vacuous
}

}  // namespace
}  // namespace mlsr::verify_test
