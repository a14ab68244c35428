// abstraction.separable_threshold (docs/abstraction-modes.md) through the synthesis:
//  - the DP bounds: the kept entries grow from the exact mode's (products ≥ tolerance) to
//    the scaled separable rows, to the unscaled ("tolerance") rows, to every entry
//    (tolerance 0), all with the same masses, so the least fixed points grow in that order
//    (the robust DP is monotone in the kept mass, values ≥ 0). Each computed bound is
//    below its own fixed point and within the certified gap of it, so the test checks
//    lower(smaller) ≤ lower(larger) + gap(larger) at every cell, and that the unscaled
//    threshold really raises the bound at x0 (else the comparison shows nothing);
//  - auto's cost estimate follows the key: wider factor rows, more multiply-adds, never
//    below what the kernel built with that threshold does;
//  - the policy file and `mlsr synth --json` record the threshold; a file without the
//    dataset (written before the key) reads as "scaled"; a bad value is refused.
#include <gtest/gtest.h>

#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/abstraction/abstraction_choice.hpp"
#include "common/core/error.hpp"
#include "common/files/hdf5_seal.hpp"
#include "common/model/grid.hpp"
#include "common/model/model.hpp"
#include "common/files/policy_table.hpp"
#include "common/spec/problem.hpp"
#include "common/abstraction/separable_abstraction.hpp"
#include "support/test_support.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr {
namespace {

// A small 2-D problem with A diagonal, noise over one to two cells and a coarse
// tolerance, so that the thresholds keep visibly different mass.
std::string problem_text(const std::string& method, double tolerance, const std::string& threshold) {
  std::string text = R"(name = "threshold"
[model]
A = [[0.85, 0.0], [0.0, 0.75]]
B = [[0.5, 0.2], [-0.1, 0.4]]
C = [[1.0, 0.0], [0.0, 1.0]]
Bw = [[0.5, 0.0], [0.0, 0.4]]
offset = [0.1, -0.05]
[state_space]
lower = [-3.0, -2.0]
upper = [3.0, 2.5]
cells = [20, 15]
[inputs]
lower = [-1.0, -1.0]
upper = [1.0, 1.0]
points = [3, 3]
[abstraction]
)";
  text += "tolerance = " + std::to_string(tolerance) + "\nmethod = \"" + method + "\"\n";
  if (!threshold.empty()) text += "separable_threshold = \"" + threshold + "\"\n";
  text += R"([spec]
formula = "!b U a"
[spec.regions.a]
lower = [1.0, -0.5]
upper = [2.5, 1.0]
[spec.regions.b]
lower = [-1.0, 1.2]
upper = [0.5, 2.5]
[[layers]]
epsilon = 0.6
[[layers]]
epsilon = 0.3
[synthesis]
tolerance = 1e-10
initial_state = [-1.8, -0.6]
)";
  return text;
}

struct Bounds {
  std::vector<double> lower;  // initial_lower_bound per cell
  double gap = 0.0;           // certified: every fixed-point value is ≤ lower + gap
  double at_x0 = 0.0;
  std::int64_t entries = 0;
};

Bounds bounds(const std::string& method, double tolerance, const std::string& threshold) {
  const Synthesis s = synthesize(parse_problem(problem_text(method, tolerance, threshold), "threshold.toml"));
  EXPECT_EQ(abstraction_method_name(s.choice.method), method);
  EXPECT_TRUE(s.dp.upper_certified) << method << " " << threshold;
  const PolicyTable t = make_policy_table(s);
  Bounds b;
  b.lower = t.initial_lower_bound;
  b.gap = s.dp.upper_certified ? std::max(0.0, s.dp.gap) : 1.0;
  b.at_x0 = initial_decision(t, *s.problem.initial_state).lower_bound;
  b.entries = s.stored_entries;
  return b;
}

// lower(small) ≤ fixed point(small) ≤ fixed point(large) ≤ lower(large) + gap(large), up to rounding.
void expect_below(const Bounds& small, const Bounds& large, const char* what) {
  ASSERT_EQ(small.lower.size(), large.lower.size());
  double worst = -1.0;
  for (size_t c = 0; c < small.lower.size(); ++c) worst = std::max(worst, small.lower[c] - large.lower[c]);
  EXPECT_LE(worst, large.gap + 1e-9) << what;
  EXPECT_LE(small.at_x0, large.at_x0 + large.gap + 1e-9) << what;
}

TEST(SeparableThreshold, BoundsGrowWithTheKeptEntriesUpToTheUntruncatedOne) {
  const double tolerance = 1e-3;
  const Bounds exact = bounds("exact", tolerance, "");
  const Bounds scaled = bounds("separable", tolerance, "scaled");
  const Bounds plain = bounds("separable", tolerance, "tolerance");
  const Bounds full = bounds("exact", 0.0, "");  // every entry: the untruncated abstraction
  expect_below(exact, scaled, "exact ≤ scaled");
  expect_below(scaled, plain, "scaled ≤ tolerance");
  expect_below(plain, full, "tolerance ≤ untruncated");
  EXPECT_GT(plain.entries, scaled.entries);
  // The default is "tolerance": the same bounds bit for bit.
  const Bounds by_default = bounds("separable", tolerance, "");
  EXPECT_EQ(by_default.lower, plain.lower);
  // Not vacuous: at x0 the unscaled threshold keeps mass that shows in the bound.
  EXPECT_GT(plain.at_x0, scaled.at_x0 + 1e-4) << "scaled " << scaled.at_x0 << " tolerance " << plain.at_x0;
  EXPECT_GT(scaled.at_x0, 0.05);
}

TEST(SeparableThreshold, AutoEstimateFollowsTheKey) {
  for (int cells : {30, 80}) {
    Problem p = parse_problem(problem_text("auto", 1e-6, ""), "threshold.toml");
    p.cells = {cells, cells + 5};
    const LinearModel model = make_linear_model(p.model);
    const Grid grid = make_grid(p, model);
    const Eigen::MatrixXd inputs = make_input_points(p.input_space, p.input_points);
    const Dfa dfa = problem_dfa(p);
    p.separable_threshold = SeparableThreshold::scaled;
    const AbstractionChoice scaled = problem_abstraction_choice(p, model, grid, dfa, std::int64_t{1} << 32);
    p.separable_threshold = SeparableThreshold::tolerance;
    const AbstractionChoice plain = problem_abstraction_choice(p, model, grid, dfa, std::int64_t{1} << 32);
    EXPECT_TRUE(scaled.separable.scaled_axis_tolerance);
    EXPECT_FALSE(plain.separable.scaled_axis_tolerance);
    EXPECT_GT(plain.separable_work, scaled.separable_work) << cells;
    EXPECT_EQ(plain.exact_work, scaled.exact_work);
    EXPECT_NE(scaled.reason.find("separable_threshold \"scaled\""), std::string::npos) << scaled.reason;
    EXPECT_EQ(plain.reason.find("separable_threshold"), std::string::npos) << plain.reason;  // the default goes unsaid
    // Against the kernel built with each threshold: never below its work, at most 35 % above.
    const int K = p.num_layers() * dfa.num_active();
    for (const AbstractionChoice* c : {&scaled, &plain}) {
      const SeparableAbstraction s =
          build_separable_abstraction(model, grid, inputs, p.truncation_tolerance, std::int64_t{1} << 32, std::nullopt, c->separable);
      const double actual = s.sweep_multiply_adds(K);
      EXPECT_GE(c->separable_work, actual) << cells << " " << separable_threshold_name(c->separable);
      EXPECT_LE(c->separable_work, 1.35 * actual) << cells << " " << separable_threshold_name(c->separable);
    }
  }
}

TEST(SeparableThreshold, AutoPicksSeparableForPackageDeliveryUnderBothThresholds) {
  Problem p = load_problem(test::source_path("experiments/package_delivery_400.toml"));
  const LinearModel model = make_linear_model(p.model);
  const Grid grid = make_grid(p, model);
  const Dfa dfa = problem_dfa(p);
  p.separable_threshold = SeparableThreshold::scaled;
  const AbstractionChoice scaled = problem_abstraction_choice(p, model, grid, dfa, std::int64_t{16} << 30);
  p.separable_threshold = SeparableThreshold::tolerance;
  const AbstractionChoice plain = problem_abstraction_choice(p, model, grid, dfa, std::int64_t{16} << 30);
  EXPECT_EQ(scaled.method, AbstractionMethod::separable) << scaled.reason;
  EXPECT_EQ(plain.method, AbstractionMethod::separable) << plain.reason;
  EXPECT_GT(plain.separable_work, scaled.separable_work);
}

TEST(SeparableThreshold, PolicyFileRecordsItAndOldFilesReadAsScaled) {
  const std::string dir = test::make_temp_dir("separable_threshold");
  const Synthesis s = synthesize(parse_problem(problem_text("separable", 1e-3, "tolerance"), "threshold.toml"));
  PolicyTable t = make_policy_table(s);
  EXPECT_EQ(t.separable_threshold, "tolerance");
  write_policy_file(dir + "/p.h5", t);
  EXPECT_EQ(read_policy_file(dir + "/p.h5").separable_threshold, "tolerance");
  // Written before the key existed: no dataset, and the threshold then was "scaled".
  const hid_t f = H5Fopen((dir + "/p.h5").c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  ASSERT_GE(H5Ldelete(f, "/abstraction/separable_threshold", H5P_DEFAULT), 0);
  H5Fclose(f);
  seal_hdf5_file(dir + "/p.h5");  // the edit broke the seal: seal it again, as if written so
  EXPECT_EQ(read_policy_file(dir + "/p.h5").separable_threshold, "scaled");
  // A value that is neither.
  t.separable_threshold = "unscaled";
  write_policy_file(dir + "/bad.h5", t);
  try {
    (void)read_policy_file(dir + "/bad.h5");
    FAIL() << "accepted";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("/abstraction/separable_threshold"), std::string::npos) << what;
    EXPECT_NE(what.find("'unscaled'"), std::string::npos) << what;
    EXPECT_NE(what.find("\"scaled\" or \"tolerance\""), std::string::npos) << what;
  }
}

TEST(SeparableThreshold, SynthJsonRecordsIt) {
  const std::string dir = test::make_temp_dir("separable_threshold_cli");
  test::write_file(dir + "/p.toml", problem_text("separable", 1e-3, "tolerance"));
  const test::CommandResult r = test::run_mlsr("synth " + dir + "/p.toml -o " + dir + "/p.h5 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("\"separable_threshold\": \"tolerance\""), std::string::npos) << r.out;
  const test::CommandResult info = test::run_mlsr("info " + dir + "/p.toml --json");
  ASSERT_EQ(info.exit_code, 0) << info.err;
  EXPECT_NE(info.out.find("\"separable_threshold\": \"tolerance\""), std::string::npos) << info.out;
}

}  // namespace
}  // namespace mlsr
