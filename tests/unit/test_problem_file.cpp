// Problem files (SPEC §10) through the real CLI: malformed files are refused
// with exit code 1 and a message naming the file, the line and the key; valid
// files parse to the values they state, with the documented defaults.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/core/error.hpp"
#include "common/spec/problem.hpp"
#include "support/test_support.hpp"

namespace {

using mlsr::test::run_mlsr;
using mlsr::test::source_path;

const char* const kBase = R"(name = "base"

[model]
A  = [[0.9]]
B  = [[0.5]]
C  = [[1.0]]
Bw = [[1.0]]

[state_space]
lower = [-10.0]
upper = [10.0]
cells = [200]

[inputs]
lower  = [-1.0]
upper  = [1.0]
points = [7]

[spec]
formula = "!p2 U p1"
[spec.regions.p1]
lower = [5.0]
upper = [6.0]
[spec.regions.p2]
lower = [6.0]
upper = [10.0]

[[layers]]
epsilon = 0.5

[[layers]]
epsilon = 0.1984
cover = { lower = [0.0], upper = [10.0] }
)";

// The base file with `from` replaced by `to` (`from` must occur exactly once).
std::string mutate(const std::string& from, const std::string& to) {
  std::string text = kBase;
  const auto pos = text.find(from);
  if (pos == std::string::npos || text.find(from, pos + 1) != std::string::npos)
    throw std::logic_error("test bug: '" + from + "' must occur exactly once in the base file");
  text.replace(pos, from.size(), to);
  return text;
}

std::string append(const std::string& extra) { return std::string(kBase) + extra; }

struct BadCase {
  std::string name;
  std::string text;
  std::string key;     // must appear in the message
  std::string marker;  // the offending line contains this ("" = no line check beyond "file:N")
};

void PrintTo(const BadCase& c, std::ostream* os) { *os << c.name; }

int line_of(const std::string& text, const std::string& marker) {
  const auto pos = text.find(marker);
  if (pos == std::string::npos) return -1;
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(pos), '\n'));
}

std::vector<BadCase> bad_cases() {
  std::vector<BadCase> c;
  // Shapes of the model matrices.
  c.push_back({"A_not_square", mutate("A  = [[0.9]]", "A  = [[0.9, 0.1]]"), "model.A", "A  = [[0.9, 0.1]]"});
  c.push_back({"A_ragged", mutate("A  = [[0.9]]", "A  = [[0.9, 0.1], [0.2]]"), "model.A", "A  = [[0.9, 0.1], [0.2]]"});
  c.push_back({"A_vector_not_matrix", mutate("A  = [[0.9]]", "A  = [0.9]"), "model.A", "A  = [0.9]"});
  c.push_back({"B_wrong_rows", mutate("B  = [[0.5]]", "B  = [[0.5], [0.1]]"), "model.B", "B  = [[0.5], [0.1]]"});
  c.push_back({"C_wrong_cols", mutate("C  = [[1.0]]", "C  = [[1.0, 0.0]]"), "model.C", "C  = [[1.0, 0.0]]"});
  c.push_back({"Bw_wrong_rows", mutate("Bw = [[1.0]]", "Bw = [[1.0], [0.0]]"), "model.Bw", "Bw = [[1.0], [0.0]]"});
  c.push_back({"A_string_entry", mutate("A  = [[0.9]]", "A  = [[\"0.9\"]]"), "model.A", "A  = [[\"0.9\"]]"});
  // Noise.
  c.push_back({"cov_not_spd", mutate("Bw = [[1.0]]", "Bw = [[1.0]]\nnoise_cov = [[-1.0]]"), "model.noise_cov",
               "noise_cov"});
  c.push_back({"cov_not_symmetric",
               mutate("Bw = [[1.0]]", "Bw = [[1.0, 0.0]]\nnoise_cov = [[1.0, 0.5], [0.2, 1.0]]"), "model.noise_cov",
               "noise_cov"});
  c.push_back({"cov_wrong_size", mutate("Bw = [[1.0]]", "Bw = [[1.0]]\nnoise_cov = [[1.0, 0.0], [0.0, 1.0]]"),
               "model.noise_cov", "noise_cov"});
  c.push_back({"mean_wrong_size", mutate("Bw = [[1.0]]", "Bw = [[1.0]]\nnoise_mean = [0.0, 1.0]"),
               "model.noise_mean", "noise_mean"});
  c.push_back({"offset_wrong_size", mutate("Bw = [[1.0]]", "Bw = [[1.0]]\noffset = [0.0, 1.0]"), "model.offset",
               "offset"});
  // Unknown keys.
  c.push_back({"unknown_top_level", mutate("name = \"base\"", "name = \"base\"\ncolour = 3"), "colour", "colour"});
  c.push_back({"unknown_in_model", mutate("Bw = [[1.0]]", "Bw = [[1.0]]\nAa = [[1.0]]"), "model.Aa", "Aa = "});
  c.push_back({"unknown_in_layer", mutate("epsilon = 0.5\n", "epsilon = 0.5\nepsilom = 0.4\n"), "layers[1].epsilom",
               "epsilom"});
  c.push_back({"unknown_in_region", mutate("lower = [5.0]\n", "lower = [5.0]\nlowr = [5.0]\n"), "spec.regions.p1.lowr",
               "lowr"});
  c.push_back({"unknown_in_cover", mutate("cover = { lower = [0.0], upper = [10.0] }",
                                          "cover = { lower = [0.0], upper = [10.0], uper = [1.0] }"),
               "layers[2].cover.uper", "uper"});
  // Types.
  c.push_back({"formula_not_string", mutate("formula = \"!p2 U p1\"", "formula = 3"), "spec.formula", "formula = 3"});
  c.push_back({"name_not_string", mutate("name = \"base\"", "name = 7"), "name", "name = 7"});
  // The name is used in file names (`mlsr run`): no separators, '..', empty or control characters.
  c.push_back({"name_with_slash", mutate("name = \"base\"", "name = \"../../etc/x\""), "name", "name = "});
  c.push_back({"name_with_backslash", mutate("name = \"base\"", "name = \"a\\\\b\""), "name", "name = "});
  c.push_back({"name_dot_dot", mutate("name = \"base\"", "name = \"..\""), "name", "name = "});
  c.push_back({"name_empty", mutate("name = \"base\"", "name = \"\""), "name", "name = "});
  c.push_back({"name_control_character", mutate("name = \"base\"", "name = \"a\\nb\""), "name", "name = "});
  // Boxes.
  c.push_back({"state_lower_above_upper", mutate("lower = [-10.0]\nupper = [10.0]", "lower = [10.0]\nupper = [-10.0]"),
               "state_space", ""});
  c.push_back({"input_lower_equals_upper", mutate("lower  = [-1.0]\nupper  = [1.0]", "lower  = [1.0]\nupper  = [1.0]"),
               "inputs", ""});
  c.push_back({"region_wrong_dimension", mutate("lower = [5.0]\nupper = [6.0]", "lower = [5.0, 1.0]\nupper = [6.0, 2.0]"),
               "spec.regions.p1.lower", "lower = [5.0, 1.0]"});
  c.push_back({"cover_wrong_dimension", mutate("cover = { lower = [0.0], upper = [10.0] }",
                                               "cover = { lower = [0.0, 1.0], upper = [10.0] }"),
               "layers[2].cover.lower", "cover = "});
  c.push_back({"region_missing_upper", mutate("lower = [6.0]\nupper = [10.0]", "lower = [6.0]"), "spec.regions.p2.upper",
               ""});
  // Cells and points.
  c.push_back({"cells_zero", mutate("cells = [200]", "cells = [0]"), "state_space.cells", "cells = [0]"});
  c.push_back({"cells_negative", mutate("cells = [200]", "cells = [-5]"), "state_space.cells", "cells = [-5]"});
  c.push_back({"cells_not_integer", mutate("cells = [200]", "cells = [2.5]"), "state_space.cells", "cells = [2.5]"});
  c.push_back({"cells_wrong_count", mutate("cells = [200]", "cells = [200, 3]"), "state_space.cells",
               "cells = [200, 3]"});
  c.push_back({"points_zero", mutate("points = [7]", "points = [0]"), "inputs.points", "points = [0]"});
  // Layers.
  c.push_back({"epsilon_not_decreasing", mutate("epsilon = 0.1984", "epsilon = 0.5"), "layers[2].epsilon",
               "epsilon = 0.5\ncover"});
  c.push_back({"epsilon_zero", mutate("epsilon = 0.5\n", "epsilon = 0.0\n"), "layers[1].epsilon", "epsilon = 0.0"});
  c.push_back({"epsilon_negative", mutate("epsilon = 0.1984", "epsilon = -0.1"), "layers[2].epsilon",
               "epsilon = -0.1"});
  c.push_back({"dfa_states_unknown", mutate("epsilon = 0.5\n", "epsilon = 0.5\ndfa_states = \"some\"\n"),
               "layers[1].dfa_states", "dfa_states"});
  // Similarity.
  c.push_back({"delta_out_of_range", append("\n[similarity]\ndelta = [[0.0, 1.5], [0.0, 0.0]]\n"), "similarity.delta",
               "delta = "});
  c.push_back({"delta_negative", append("\n[similarity]\ndelta = [[0.0, 0.1], [-0.01, 0.0]]\n"), "similarity.delta",
               "delta = "});
  c.push_back({"delta_wrong_shape", append("\n[similarity]\ndelta = [[0.0]]\n"), "similarity.delta", "delta = "});
  c.push_back({"D_violates_CtC", append("\n[similarity]\nD = [[0.5]]\n"), "similarity.D", "D = "});
  c.push_back({"D_wrong_shape", append("\n[similarity]\nD = [[1.0, 0.0], [0.0, 1.0]]\n"), "similarity.D", "D = "});
  // Switching.
  c.push_back({"rule_layer_missing", append("\n[switching]\nmode = \"fixed\"\n[[switching.rules]]\nfrom = 1\nto = 3\n"),
               "switching.rules[1].to", "to = 3"});
  c.push_back({"rule_layer_zero", append("\n[switching]\nmode = \"fixed\"\n[[switching.rules]]\nfrom = 0\nto = 1\n"),
               "switching.rules[1].from", "from = 0"});
  c.push_back({"fixed_without_rules", append("\n[switching]\nmode = \"fixed\"\n"), "switching.rules", ""});
  c.push_back({"mode_unknown", append("\n[switching]\nmode = \"fast\"\n"), "switching.mode", "mode = "});
  c.push_back({"rule_region_wrong_dimension",
               append("\n[switching]\nmode = \"fixed\"\n[[switching.rules]]\nfrom = 1\nto = 1\n"
                      "region = { lower = [0.0, 0.0], upper = [1.0, 1.0] }\n"),
               "switching.rules[1].region.lower", "region = "});
  // Other sections.
  c.push_back({"tolerance_negative", append("\n[abstraction]\ntolerance = -1e-9\n"), "abstraction.tolerance",
               "tolerance = "});
  c.push_back({"separable_threshold_unknown", append("\n[abstraction]\nseparable_threshold = \"unscaled\"\n"),
               "abstraction.separable_threshold", "separable_threshold = "});
  c.push_back({"separable_threshold_not_string", append("\n[abstraction]\nseparable_threshold = 1e-6\n"),
               "abstraction.separable_threshold", "separable_threshold = "});
  c.push_back({"threshold_above_one", append("\n[synthesis]\nthreshold = 1.5\n"), "synthesis.threshold",
               "threshold = "});
  c.push_back({"initial_state_wrong_dimension", append("\n[synthesis]\ninitial_state = [1.0, 2.0]\n"),
               "synthesis.initial_state", "initial_state = "});
  c.push_back({"confidence_one", append("\n[verify]\nconfidence = 1.0\n"), "verify.confidence", "confidence = "});
  c.push_back({"initial_states_bad_string", append("\n[verify]\ninitial_states = \"corners\"\n"),
               "verify.initial_states", "initial_states = "});
  c.push_back({"region_name_is_operator", mutate("[spec.regions.p2]", "[spec.regions.G]"), "spec.regions.G", ""});
  // Structure.
  c.push_back({"missing_inputs_table", mutate("[inputs]\nlower  = [-1.0]\nupper  = [1.0]\npoints = [7]\n", ""), "inputs",
               ""});
  c.push_back({"missing_model_A", mutate("A  = [[0.9]]\n", ""), "model.A", ""});
  c.push_back({"missing_layers", mutate("[[layers]]\nepsilon = 0.5\n\n[[layers]]\nepsilon = 0.1984\n"
                                        "cover = { lower = [0.0], upper = [10.0] }\n",
                                        ""),
               "layers", ""});
  c.push_back({"model_not_table", mutate("[model]\nA  = [[0.9]]\nB  = [[0.5]]\nC  = [[1.0]]\nBw = [[1.0]]\n",
                                         "model = 1\n"),
               "model", "model = 1"});
  return c;
}

class ProblemFileBad : public ::testing::TestWithParam<BadCase> {};

// Set MLSR_TEST_SHOW_ERRORS=1 to print every message (to review their wording).
TEST_P(ProblemFileBad, RefusedWithFileLineAndKey) {
  const BadCase& c = GetParam();
  const std::string dir = mlsr::test::make_temp_dir("bad-problem");
  const std::string path = dir + "/" + c.name + ".toml";
  mlsr::test::write_file(path, c.text);
  const auto r = run_mlsr("info " + path);
  std::filesystem::remove_all(dir);
  if (std::getenv("MLSR_TEST_SHOW_ERRORS")) std::cerr << c.name << ": " << r.err;
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_NE(r.err.find(path + ":"), std::string::npos) << "file not named: " << r.err;
  EXPECT_NE(r.err.find("'" + c.key + "'"), std::string::npos) << "key '" << c.key << "' not named: " << r.err;
  // "file:LINE:"
  const auto at = r.err.find(path + ":");
  if (at != std::string::npos) {
    const char next = r.err[at + path.size() + 1];
    EXPECT_TRUE(std::isdigit(static_cast<unsigned char>(next))) << "no line number: " << r.err;
  }
  if (!c.marker.empty()) {
    const int line = line_of(c.text, c.marker);
    ASSERT_GT(line, 0) << "test bug: marker not found";
    EXPECT_NE(r.err.find(path + ":" + std::to_string(line) + ":"), std::string::npos)
        << "expected line " << line << ": " << r.err;
  }
}

INSTANTIATE_TEST_SUITE_P(Cases, ProblemFileBad, ::testing::ValuesIn(bad_cases()),
                         [](const ::testing::TestParamInfo<BadCase>& test) { return test.param.name; });

TEST(ProblemFileBadCount, AtLeastFifteen) { EXPECT_GE(bad_cases().size(), 15u); }

TEST(ProblemFileErrors, InvalidTomlSyntax) {
  const std::string dir = mlsr::test::make_temp_dir("bad-toml");
  const std::string path = dir + "/syntax.toml";
  const std::string text = mutate("B  = [[0.5]]", "B  = [[0.5]");
  mlsr::test::write_file(path, text);
  const auto r = run_mlsr("info " + path);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find(path + ":"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("TOML"), std::string::npos) << r.err;
  // The error is reported at the broken line or the next (where the parser notices).
  const int line = line_of(text, "B  = [[0.5]");
  const bool here = r.err.find(path + ":" + std::to_string(line) + ":") != std::string::npos ||
                    r.err.find(path + ":" + std::to_string(line + 1) + ":") != std::string::npos;
  EXPECT_TRUE(here) << "expected line " << line << ": " << r.err;
  std::filesystem::remove_all(dir);
}

TEST(ProblemFileErrors, MissingFile) {
  const auto r = run_mlsr("info /nonexistent/dir/problem.toml");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("/nonexistent/dir/problem.toml"), std::string::npos) << r.err;
}

// The value and what is accepted are named too.
TEST(ProblemFileErrors, MessageNamesValueAndAccepted) {
  try {
    (void)mlsr::parse_problem(mutate("cells = [200]", "cells = [-5]"), "x.toml");
    FAIL() << "accepted";
  } catch (const mlsr::Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("-5"), std::string::npos) << what;
    EXPECT_NE(what.find("expected"), std::string::npos) << what;
    EXPECT_NE(what.find("x.toml:12:"), std::string::npos) << what;
  }
  try {
    (void)mlsr::parse_problem(mutate("formula = \"!p2 U p1\"", "formula = 3"), "x.toml");
    FAIL() << "accepted";
  } catch (const mlsr::Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("value 3"), std::string::npos) << what;
    EXPECT_NE(what.find("a string"), std::string::npos) << what;
  }
}

// abstraction.separable_threshold: both values parse, "tolerance" is the default, and a bad
// value is refused naming the key, the value and what is accepted.
TEST(ProblemFile, SeparableThresholdValues) {
  EXPECT_EQ(mlsr::parse_problem(std::string(kBase)).separable_threshold, mlsr::SeparableThreshold::tolerance);
  EXPECT_EQ(mlsr::parse_problem(append("\n[abstraction]\nseparable_threshold = \"scaled\"\n")).separable_threshold,
            mlsr::SeparableThreshold::scaled);
  EXPECT_EQ(mlsr::parse_problem(append("\n[abstraction]\nseparable_threshold = \"tolerance\"\n")).separable_threshold,
            mlsr::SeparableThreshold::tolerance);
  try {
    (void)mlsr::parse_problem(append("\n[abstraction]\nmethod = \"separable\"\nseparable_threshold = \"Scaled\"\n"),
                              "x.toml");
    FAIL() << "accepted";
  } catch (const mlsr::Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("key 'abstraction.separable_threshold'"), std::string::npos) << what;
    EXPECT_NE(what.find("value \"Scaled\""), std::string::npos) << what;
    EXPECT_NE(what.find("expected \"scaled\" or \"tolerance\""), std::string::npos) << what;
  }
}

// ---------------------------------------------------------------------------
// Valid files

TEST(ProblemFile, CarParkHasSpecValues) {
  const mlsr::Problem p = mlsr::load_problem(source_path("experiments/carpark1d.toml"));
  EXPECT_EQ(p.name, "carpark1d");
  ASSERT_EQ(p.state_dim(), 1);
  ASSERT_EQ(p.input_dim(), 1);
  ASSERT_EQ(p.output_dim(), 1);
  ASSERT_EQ(p.noise_dim(), 1);
  EXPECT_EQ(p.model.A(0, 0), 0.9);
  EXPECT_EQ(p.model.B(0, 0), 0.5);
  EXPECT_EQ(p.model.C(0, 0), 1.0);
  EXPECT_EQ(p.model.Bw(0, 0), 1.0);
  EXPECT_EQ(p.model.offset(0), 0.0);
  EXPECT_EQ(p.model.noise_mean(0), 0.0);
  EXPECT_EQ(p.model.noise_cov(0, 0), 1.0);
  EXPECT_EQ(p.state_space.lower(0), -10.0);
  EXPECT_EQ(p.state_space.upper(0), 10.0);
  EXPECT_EQ(p.cells, std::vector<int>{200});
  EXPECT_EQ(p.input_space.lower(0), -1.0);
  EXPECT_EQ(p.input_space.upper(0), 1.0);
  EXPECT_EQ(p.input_points, std::vector<int>{7});
  EXPECT_EQ(p.formula, "!p2 U p1");
  ASSERT_EQ(p.regions.size(), 2u);
  EXPECT_EQ(p.regions[0].name, "p1");
  EXPECT_EQ(p.regions[0].box.lower(0), 5.0);
  EXPECT_EQ(p.regions[0].box.upper(0), 6.0);
  EXPECT_EQ(p.regions[1].name, "p2");
  EXPECT_EQ(p.regions[1].box.lower(0), 6.0);
  EXPECT_EQ(p.regions[1].box.upper(0), 10.0);
  EXPECT_EQ(p.atom_names(), (std::vector<std::string>{"p1", "p2"}));
  ASSERT_EQ(p.num_layers(), 2);
  EXPECT_EQ(p.layers[0].epsilon, 0.5);
  EXPECT_FALSE(p.layers[0].cover.has_value());
  EXPECT_EQ(p.layers[1].epsilon, 0.1984);
  ASSERT_TRUE(p.layers[1].cover.has_value());
  EXPECT_EQ(p.layers[1].cover->lower(0), 0.0);
  EXPECT_EQ(p.layers[1].cover->upper(0), 10.0);
  ASSERT_TRUE(p.D.has_value());
  EXPECT_EQ((*p.D)(0, 0), 1.0);
  ASSERT_TRUE(p.initial_state.has_value());
  EXPECT_EQ((*p.initial_state)(0), -8.0);
  EXPECT_EQ(p.switching_mode, mlsr::SwitchingMode::optimal);
  EXPECT_EQ(p.truncation_tolerance, 1e-9);
}

TEST(ProblemFile, DefaultsApply) {
  // p = 2 noise inputs so that the default Σ = I has the right size.
  std::string text = mutate("Bw = [[1.0]]", "Bw = [[1.0, 0.5]]");
  text.erase(0, text.find('\n') + 1);  // no `name`
  const mlsr::Problem p = mlsr::parse_problem(text, "/some/dir/my_problem.toml");
  EXPECT_EQ(p.name, "my_problem");  // file stem when `name` is absent
  EXPECT_EQ(p.source_path, "/some/dir/my_problem.toml");
  ASSERT_EQ(p.noise_dim(), 2);
  EXPECT_TRUE(p.model.noise_cov == Eigen::MatrixXd::Identity(2, 2));
  EXPECT_TRUE(p.model.noise_mean == Eigen::VectorXd::Zero(2));
  EXPECT_TRUE(p.model.offset == Eigen::VectorXd::Zero(1));
  EXPECT_EQ(p.truncation_tolerance, 1e-9);
  EXPECT_EQ(p.abstraction_method, mlsr::AbstractionMethod::automatic);
  EXPECT_EQ(p.separable_threshold, mlsr::SeparableThreshold::tolerance);
  EXPECT_EQ(p.layers[0].dfa_states, mlsr::LayerDfaStates::all);
  EXPECT_FALSE(p.D.has_value());
  EXPECT_FALSE(p.delta_override.has_value());
  EXPECT_EQ(p.lambda_grid, 100);
  EXPECT_EQ(p.switching_mode, mlsr::SwitchingMode::optimal);
  EXPECT_TRUE(p.switching_rules.empty());
  EXPECT_EQ(p.synthesis_tolerance, 1e-6);
  EXPECT_EQ(p.max_iterations, 10000);
  EXPECT_FALSE(p.initial_state.has_value());
  EXPECT_FALSE(p.threshold.has_value());
  EXPECT_EQ(p.verify.samples, 2000);
  EXPECT_EQ(p.verify.horizon, 1000);
  EXPECT_EQ(p.verify.seed, 1u);
  EXPECT_EQ(p.verify.confidence, 0.99);
  EXPECT_TRUE(p.verify.initial_states.empty());
  EXPECT_EQ(p.source_text, text);
}

// Every optional section of SPEC §10, with 1-based layer numbers becoming 0-based.
TEST(ProblemFile, FullExampleParses) {
  const std::string full = mutate("Bw = [[1.0]]", "Bw = [[2.0]]\noffset = [0.25]\nnoise_mean = [0.5]\nnoise_cov = [[0.25]]") +
                           R"(dfa_states = "self-loop"

[abstraction]
tolerance = 1e-7
separable_threshold = "tolerance"

[similarity]
D = [[1.5]]
delta = [[0.0, 0.12], [0.0, 0.012]]
lambda_grid = 50

[switching]
mode = "fixed"
[[switching.rules]]
from = 1
to = 1
region = { lower = [-10.0], upper = [3.0] }
[[switching.rules]]
from = 1
to = 2
region = { lower = [3.0], upper = [10.0] }
[[switching.rules]]
from = 2
to = 2

[synthesis]
tolerance = 1e-5
max_iterations = 500
initial_state = [-2.0]
threshold = 0.4

[verify]
samples = 300
horizon = 40
seed = 17
confidence = 0.95
initial_states = [[-2.0], [1.5]]
)";
  const mlsr::Problem p = mlsr::parse_problem(full, "full.toml");
  EXPECT_EQ(p.name, "base");
  EXPECT_EQ(p.model.Bw(0, 0), 2.0);
  EXPECT_EQ(p.model.offset(0), 0.25);
  EXPECT_EQ(p.model.noise_mean(0), 0.5);
  EXPECT_EQ(p.model.noise_cov(0, 0), 0.25);
  EXPECT_EQ(p.truncation_tolerance, 1e-7);
  EXPECT_EQ(p.separable_threshold, mlsr::SeparableThreshold::tolerance);
  EXPECT_EQ(p.layers[1].dfa_states, mlsr::LayerDfaStates::self_loop);
  EXPECT_EQ(p.layers[0].dfa_states, mlsr::LayerDfaStates::all);
  ASSERT_TRUE(p.D.has_value());
  EXPECT_EQ((*p.D)(0, 0), 1.5);
  ASSERT_TRUE(p.delta_override.has_value());
  EXPECT_EQ((*p.delta_override)(0, 1), 0.12);
  EXPECT_EQ((*p.delta_override)(1, 1), 0.012);
  EXPECT_EQ(p.lambda_grid, 50);
  EXPECT_EQ(p.switching_mode, mlsr::SwitchingMode::fixed);
  ASSERT_EQ(p.switching_rules.size(), 3u);
  EXPECT_EQ(p.switching_rules[0].from, 0);
  EXPECT_EQ(p.switching_rules[0].to, 0);
  ASSERT_TRUE(p.switching_rules[0].region.has_value());
  EXPECT_EQ(p.switching_rules[0].region->upper(0), 3.0);
  EXPECT_EQ(p.switching_rules[1].from, 0);
  EXPECT_EQ(p.switching_rules[1].to, 1);
  EXPECT_EQ(p.switching_rules[1].region->lower(0), 3.0);
  EXPECT_EQ(p.switching_rules[2].from, 1);
  EXPECT_EQ(p.switching_rules[2].to, 1);
  EXPECT_FALSE(p.switching_rules[2].region.has_value());
  EXPECT_EQ(p.synthesis_tolerance, 1e-5);
  EXPECT_EQ(p.max_iterations, 500);
  EXPECT_EQ((*p.initial_state)(0), -2.0);
  EXPECT_EQ(*p.threshold, 0.4);
  EXPECT_EQ(p.verify.samples, 300);
  EXPECT_EQ(p.verify.horizon, 40);
  EXPECT_EQ(p.verify.seed, 17u);
  EXPECT_EQ(p.verify.confidence, 0.95);
  ASSERT_EQ(p.verify.initial_states.size(), 2u);
  EXPECT_EQ(p.verify.initial_states[1](0), 1.5);
}

// Integers are accepted where numbers are expected (TOML `1` vs `1.0`).
TEST(ProblemFile, IntegersAsNumbers) {
  const mlsr::Problem p = mlsr::parse_problem(mutate("lower = [-10.0]\nupper = [10.0]", "lower = [-10]\nupper = [10]"));
  EXPECT_EQ(p.state_space.lower(0), -10.0);
  EXPECT_EQ(p.state_space.upper(0), 10.0);
}

TEST(InfoCommand, CarParkText) {
  const auto r = run_mlsr("info " + source_path("experiments/carpark1d.toml"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("cells        200\n"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("inputs       7\n"), std::string::npos) << r.out;
  const auto mem = r.out.find("memory");
  ASSERT_NE(mem, std::string::npos) << r.out;
  const std::string line = r.out.substr(mem, r.out.find('\n', mem) - mem);
  EXPECT_TRUE(line.find("MiB") != std::string::npos || line.find("KiB") != std::string::npos) << line;
  EXPECT_NE(line.find_first_of("0123456789"), std::string::npos) << line;
}

TEST(InfoCommand, CarParkJson) {
  const auto r = run_mlsr("info --json " + source_path("experiments/carpark1d.toml"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json j;
  ASSERT_NO_THROW(j = nlohmann::json::parse(r.out)) << r.out;  // one object, nothing else
  ASSERT_TRUE(j.is_object());
  EXPECT_EQ(j.at("num_cells").get<std::int64_t>(), 200);
  EXPECT_EQ(j.at("num_inputs").get<std::int64_t>(), 7);
  EXPECT_GT(j.at("memory_bytes_bound").get<std::int64_t>(), 0);
  EXPECT_EQ(j.at("num_layers").get<int>(), 2);
  EXPECT_EQ(j.at("rotated_grid").get<bool>(), false);
}

TEST(InfoCommand, BuildReportsExactSize) {
  const auto r = run_mlsr("info --json --build " + source_path("experiments/carpark1d.toml"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  const auto nnz = j.at("nonzeros").get<std::int64_t>();
  EXPECT_GT(nnz, 200 * 7);
  EXPECT_LE(nnz, j.at("nonzeros_bound").get<std::int64_t>());
  EXPECT_LE(j.at("max_truncated_mass").get<double>(), 1e-6);
}


// The abstraction must not depend on how many threads the OpenMP runtime
// actually grants (OMP_THREAD_LIMIT, OMP_DYNAMIC, nested regions).
TEST(InfoCommand, BuildUnderThreadLimit) {
  const std::string dir = mlsr::test::make_temp_dir("thread-limit");
  const std::string command = "OMP_NUM_THREADS=2 OMP_THREAD_LIMIT=1 " + std::string(MLSR_BINARY) + " info --json --build " +
                              source_path("experiments/carpark1d.toml") + " >" + dir + "/out 2>" + dir + "/err";
  const int status = std::system(command.c_str());
  const std::string err = mlsr::test::read_file(dir + "/err");
  std::filesystem::remove_all(dir);
  EXPECT_EQ(status, 0) << "`mlsr info --build` with OMP_NUM_THREADS=2 OMP_THREAD_LIMIT=1 failed: " << err;
}

// `mlsr info` reports the DP's memory as the synthesis checks it: on carpark1d with 1000
// cells (snapped, an abstraction of a few tens of KiB below its DP) and a limit between the
// abstraction and the DP, info says the abstraction fits and the DP does not, and its
// figure and message are those of `mlsr synth`'s refusal (the same DpMemoryInput).
TEST(InfoCommand, DpMemoryIsTheFigureSynthRefusesWith) {
  const std::string dir = mlsr::test::make_temp_dir("info_dp_memory");
  const std::string path = mlsr::test::write_carpark_1000(dir);

  const auto unlimited = run_mlsr("info --json " + path);
  ASSERT_EQ(unlimited.exit_code, 0) << unlimited.err;
  const nlohmann::json f = nlohmann::json::parse(unlimited.out);
  const nlohmann::json& fd = f.at("dp_memory");
  EXPECT_TRUE(fd.at("fits").get<bool>());
  EXPECT_EQ(fd.at("method").get<std::string>(), "snapped");
  EXPECT_EQ(fd.at("layers").get<int>(), 2);
  EXPECT_EQ(fd.at("cells").get<std::int64_t>(), 1000);
  const auto needed = fd.at("bytes_without_policy_steps").get<std::int64_t>();
  EXPECT_GT(fd.at("labels_bytes").get<std::int64_t>(), 1000 * 8) << "at least the labels' offsets of every layer";
  EXPECT_GE(fd.at("bytes").get<std::int64_t>(), needed);
  const auto snapped = f.at("snapped_bytes_bound").get<std::int64_t>();
  ASSERT_LT(2 * snapped, needed) << "the abstraction must fit where the DP does not";

  // A limit between the abstraction and the DP.
  char gib[64];
  std::snprintf(gib, sizeof gib, "%.17g", 0.5 * static_cast<double>(snapped + needed) / (1 << 30));
  const auto limited = run_mlsr("info --json --memory-limit " + std::string(gib) + " " + path);
  ASSERT_EQ(limited.exit_code, 0) << limited.err;
  const nlohmann::json l = nlohmann::json::parse(limited.out);
  const nlohmann::json& ld = l.at("dp_memory");
  EXPECT_TRUE(l.at("any_abstraction_fits").get<bool>());
  EXPECT_FALSE(ld.at("fits").get<bool>());
  EXPECT_FALSE(ld.at("fits_with_policy_steps").get<bool>());
  EXPECT_EQ(ld.at("bytes_without_policy_steps").get<std::int64_t>(), needed) << "the limit does not change the figure";
  const std::string message = ld.at("does_not_fit").get<std::string>();
  EXPECT_NE(message.find("what would be accepted"), std::string::npos) << message;
  EXPECT_NE(message.find("ε-labels and layer structure"), std::string::npos) << message;

  const auto refused = run_mlsr("synth " + path + " -o " + dir + "/p.h5 --memory-limit " + std::string(gib));
  EXPECT_EQ(refused.exit_code, 1) << refused.err;
  EXPECT_NE(refused.err.find(message), std::string::npos) << "info: " << message << "\nsynth: " << refused.err;
  EXPECT_NE(refused.err.find("needs about " + ld.at("summary").get<std::string>()), std::string::npos) << refused.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/p.h5"));

  // The text output says so too.
  const auto shown = run_mlsr("info --memory-limit " + std::string(gib) + " " + path);
  ASSERT_EQ(shown.exit_code, 0) << shown.err;
  EXPECT_NE(shown.out.find("DP memory"), std::string::npos) << shown.out;
  EXPECT_NE(shown.out.find("does NOT fit"), std::string::npos) << shown.out;
  EXPECT_NE(shown.out.find(message), std::string::npos) << shown.out;
  std::filesystem::remove_all(dir);
}

// With [layers_auto] info sizes the DP (and the method) for the most layers the layer
// search tries: the count, or LayersAuto::max_auto_layers for "auto", and says so.
TEST(InfoCommand, DpMemoryOfLayersAutoUsesTheMostLayersTried) {
  const std::string dir = mlsr::test::make_temp_dir("info_layers_auto");
  std::string text = mlsr::test::read_file(source_path("experiments/carpark1d.toml"));
  const auto layers = text.find("[[layers]]"), similarity = text.find("[similarity]");
  ASSERT_NE(layers, std::string::npos);
  ASSERT_NE(similarity, std::string::npos);
  for (const std::string count : {"3", "\"auto\""}) {
    std::string edited = text;
    edited.replace(layers, similarity - layers, "[layers_auto]\ncount = " + count + "\n\n");
    const std::string path = dir + "/auto.toml";
    mlsr::test::write_file(path, edited);
    const auto r = run_mlsr("info --json " + path);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const nlohmann::json d = nlohmann::json::parse(r.out).at("dp_memory");
    EXPECT_EQ(d.at("layers").get<int>(), count == "3" ? 3 : mlsr::LayersAuto::max_auto_layers) << r.out;
    EXPECT_TRUE(d.contains("layers_note")) << r.out;
    const auto shown = run_mlsr("info " + path);
    EXPECT_NE(shown.out.find("the most layers the layer search tries"), std::string::npos) << shown.out;
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
