// The field's benchmark problems (experiments/benchmarks/): every file parses and has the
// sizes its header states; the 7-D building model (singular noise) and a grid that cannot
// be indexed are refused by `mlsr info` and `mlsr synth` with exit 1, an explanation that
// names the key, the value and what would work, and nothing written.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "common/logic/dfa.hpp"
#include "common/core/error.hpp"
#include "common/model/grid.hpp"
#include "common/model/model.hpp"
#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr {
namespace {

std::string benchmark(const std::string& name) { return test::source_path("experiments/benchmarks/" + name + ".toml"); }

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

bool directory_empty(const std::string& dir) { return std::filesystem::is_empty(dir); }

struct Sizes {
  const char* name;
  int n;
  std::int64_t cells;
  std::int64_t inputs;
  int dfa_states;
};

TEST(BenchmarkProblems, EveryFileParsesWithTheStatedSizes) {
  // DFA sizes: G[0,6] comfort is 7 active states + accepting + sink; G[0,4] safe & X[5]
  // target is 6 active + accepting + sink; the until formulas as in the 2-D experiments.
  const Sizes all[] = {
      {"bas4d", 4, 100 * 100 * 14 * 14, 15, 9},
      {"integrator_chain_2", 2, 400 * 400, 3, 8},
      {"integrator_chain_3", 3, 100 * 100 * 100, 3, 8},
      {"syscore_carpark2d", 2, 200 * 200, 9, 3},
      {"syscore_carpark2d_bilayer", 2, 200 * 200, 9, 3},
      {"syscore_package_delivery", 2, 400 * 400, 9, 3},
      {"syscore_package_delivery_bilayer", 2, 400 * 400, 9, 3},
  };
  for (const Sizes& s : all) {
    const Problem p = load_problem(benchmark(s.name));
    EXPECT_EQ(p.state_dim(), s.n) << s.name;
    const LinearModel model = make_linear_model(p.model);
    const Grid grid = make_grid(p, model);
    EXPECT_EQ(grid.num_cells, s.cells) << s.name;
    EXPECT_EQ(make_input_points(p.input_space, p.input_points).rows(), s.inputs) << s.name;
    EXPECT_EQ(problem_dfa(p).num_states, s.dfa_states) << s.name;
    ASSERT_TRUE(p.initial_state.has_value()) << s.name << ": the table reports the bound at x0";
    ASSERT_FALSE(p.verify.initial_states.empty()) << s.name;
    EXPECT_LT((p.verify.initial_states.front() - *p.initial_state).cwiseAbs().maxCoeff(), 1e-12)
        << s.name << ": x0 must be the first verified initial state";
  }
}

// The benchmark table was first measured with the formulas written as X-conjunctions; the
// files now use the bounded operators. Both give DFAs of the same size that agree on every
// word of up to 8 letters (acceptance and sink at every prefix), so the table still holds.
TEST(BenchmarkProblems, BoundedFormulasAreTheirHandExpansions) {
  struct Pair {
    const char* bounded;
    const char* expanded;
    std::vector<std::string> ap;
  };
  const Pair pairs[] = {
      {"G[0,6] comfort",
       "comfort & X comfort & X X comfort & X X X comfort & X X X X comfort & X X X X X comfort & X X X X X X comfort",
       {"comfort"}},
      {"G[0,4] safe & X[5] target", "safe & X safe & X X safe & X X X safe & X X X X safe & X X X X X target",
       {"safe", "target"}},
  };
  for (const Pair& pair : pairs) {
    const Dfa a = build_dfa(pair.bounded, pair.ap), b = build_dfa(pair.expanded, pair.ap);
    ASSERT_EQ(a.num_states, b.num_states) << pair.bounded;
    const int letters = a.num_letters();
    std::vector<std::pair<int, int>> frontier = {{a.initial, b.initial}};
    for (int length = 1; length <= 8; ++length) {
      std::vector<std::pair<int, int>> next;
      for (const auto& [qa, qb] : frontier)
        for (int letter = 0; letter < letters; ++letter) {
          const int ra = a.next(qa, static_cast<std::uint32_t>(letter)), rb = b.next(qb, static_cast<std::uint32_t>(letter));
          ASSERT_EQ(a.accepting[ra], b.accepting[rb]) << pair.bounded << ", length " << length;
          ASSERT_EQ(a.sink[ra], b.sink[rb]) << pair.bounded << ", length " << length;
          next.emplace_back(ra, rb);
        }
      frontier = std::move(next);
    }
  }
}

TEST(BenchmarkProblems, Bas7dEquilibriumInitialStateIsWhatTheHeaderSays) {
  // x0: x1 = 20, x2..x7 the equilibrium of their rows under u = 18.5 with the noise at its mean.
  const Problem p = load_problem(benchmark("bas7d"));
  ASSERT_TRUE(p.initial_state.has_value());
  const Eigen::VectorXd& x0 = *p.initial_state;
  const Eigen::VectorXd next =
      p.model.A * x0 + p.model.B * Eigen::VectorXd::Constant(1, 18.5) + p.model.offset + p.model.Bw * p.model.noise_mean;
  EXPECT_DOUBLE_EQ(x0(0), 20.0);
  for (int i = 1; i < 7; ++i) EXPECT_NEAR(next(i), x0(i), 2e-4) << "row " << i + 1 << " is not at equilibrium";
}

TEST(BenchmarkProblems, Bas7dSingularNoiseIsExplainedByInfoAndSynth) {
  const std::string dir = test::make_temp_dir("bas7d_refused");
  const std::vector<std::string> commands = {"info", "info --json", "synth -o " + dir + "/p.h5",
                                             "synth --json -o " + dir + "/p.h5"};
  for (const std::string& command : commands) {
    const std::string verb = command.substr(0, command.find(' ') == std::string::npos ? command.size() : command.find(' '));
    const std::string rest = command.size() > verb.size() ? command.substr(verb.size()) : "";
    const test::CommandResult r = test::run_mlsr(verb + " " + benchmark("bas7d") + rest);
    EXPECT_EQ(r.exit_code, 1) << command << ": " << r.err;
    EXPECT_TRUE(r.out.empty()) << command << ": nothing on stdout on bad input, got " << r.out;
    EXPECT_TRUE(contains(r.err, "bas7d.toml")) << r.err;
    EXPECT_TRUE(contains(r.err, "model.Bw")) << r.err;
    EXPECT_TRUE(contains(r.err, "singular (rank 4 of n = 7")) << r.err;
    EXPECT_TRUE(contains(r.err, "no noise reaches x7")) << r.err;
    EXPECT_TRUE(contains(r.err, "[reduction] section (SPEC §12)")) << r.err;
    EXPECT_TRUE(directory_empty(dir)) << command << ": nothing may be written";
  }
}

TEST(BenchmarkProblems, SingularNoiseMessageNamesWhatWouldWorkInTheLibrary) {
  Problem p = load_problem(benchmark("bas7d"));
  try {
    synthesize(p);
    ADD_FAILURE() << "singular noise accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::bad_input);
    EXPECT_TRUE(contains(e.what(), "full row rank 7")) << e.what();
  }
}

TEST(BenchmarkProblems, AGridTooLargeToIndexIsExplainedByInfoAndSynth) {
  const std::string dir = test::make_temp_dir("grid_too_large");
  std::string text = test::read_file(benchmark("bas4d"));
  const std::string key = "cells = [100, 100, 14, 14]";
  ASSERT_TRUE(contains(text, key));
  text.replace(text.find(key), key.size(), "cells = [1000, 1000, 100, 100]");
  test::write_file(dir + "/big.toml", text);
  for (const std::string verb : {"info", "synth"}) {
    const test::CommandResult r =
        test::run_mlsr(verb + " " + dir + "/big.toml" + (verb == "synth" ? " -o " + dir + "/big.h5" : ""));
    EXPECT_EQ(r.exit_code, 1) << verb << ": " << r.err;
    EXPECT_TRUE(contains(r.err, "big.toml")) << r.err;
    EXPECT_TRUE(contains(r.err, "state_space.cells = [1000, 1000, 100, 100]")) << r.err;
    EXPECT_TRUE(contains(r.err, "1e+10 cells in 4 dimensions")) << r.err;
    EXPECT_TRUE(contains(r.err, "a coarser grid")) << r.err;
    EXPECT_TRUE(contains(r.err, "[reduction] section")) << r.err;
  }
  std::filesystem::remove(dir + "/big.toml");
  EXPECT_TRUE(directory_empty(dir)) << "nothing may be written";
}

TEST(BenchmarkProblems, InfoSaysWhatWouldWorkWhenNoAbstractionFits) {
  const test::CommandResult r = test::run_mlsr("info " + benchmark("bas4d") + " --memory-limit 0.001");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(contains(r.out, "verdict      no form of the abstraction fits")) << r.out;
  EXPECT_TRUE(contains(r.out, "a coarser grid (state_space.cells)")) << r.out;
  const test::CommandResult j = test::run_mlsr("info " + benchmark("bas4d") + " --json");
  ASSERT_EQ(j.exit_code, 0) << j.err;
  EXPECT_TRUE(contains(j.out, "\"any_abstraction_fits\": true")) << j.out;
  EXPECT_FALSE(contains(j.out, "does_not_fit")) << j.out;
}

}  // namespace
}  // namespace mlsr
