// The DP's memory (synth/pipeline/dp_memory.hpp) and what the synthesis does with it:
//  - the estimate bounds what a DP run really allocates: the growth of the peak resident
//    set of one robust_dynamic_program call, measured in a fresh child process (this test
//    binary run again on one test, the peak reset through /proc/self/clear_refs just before
//    the call) in the exact, separable and snapped modes, with policy steps forced and
//    without; estimate without the labels (allocated before the call) ≥ measured and
//    ≤ 3 × measured; the labels' component equals the built labels' bytes (plus the heap
//    their construction can leave) and is ≥ the resident set's growth over their
//    construction; its bound before they are built is ≥ it;
//  - successor_bound is ≥ the successors of built labels wherever the ε-balls meet two
//    or more regions (overlapping and adjacent boxes), for several layers;
//  - the check before the abstraction is built uses bounds that cover the built sizes;
//  - a --memory-limit between the DP without and with the policy steps' GMRES basis runs
//    without policy steps and says so; below it the synthesis is refused (exit 1, the
//    message, no policy file);
//  - sweep = "gauss-seidel" is reported as unused in the separable and snapped modes;
//  - with synthesis.progress_slack, the progress optimisation's growth of the peak resident set
//    after the DP (its steps sweeps and its fixed-policy re-evaluation, measured in a child as
//    above) is within what the estimate allows beyond the arrays held after the DP, and the
//    estimate has no progress part without it.
#include <gtest/gtest.h>
#include <malloc.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "common/abstraction/abstraction.hpp"
#include "common/core/memory.hpp"
#include "common/spec/problem.hpp"
#include "common/model/slab_partition.hpp"
#include "support/test_support.hpp"
#include "synth/pipeline/dp_memory.hpp"
#include "synth/pipeline/progress_stage.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr {
namespace {

// A 2-D problem whose DP (200 × 200 cells of 0.06, 2 layers × 2 active DFA states, 4 inputs) is
// tens of MB, with a narrow kernel so that the exact abstraction stays small too.
std::string measured_problem(const std::string& method) {
  // The snapped abstraction's deviation set is box[−g, g]: with σ = g/2 its δ would be near 1
  // and the values 0 after a few sweeps, so it gets σ = 2g.
  const std::string noise = method == "snapped" ? "0.12" : "0.03";
  return "name = \"dp_memory\"\n"
         "[model]\nA = [[0.9, 0.0], [0.0, 0.9]]\nB = [[1.0, 0.0], [0.0, 1.0]]\nC = [[1.0, 0.0], [0.0, 1.0]]\n"
         "Bw = [[" + noise + ", 0.0], [0.0, " + noise + "]]\n"
         "[state_space]\nlower = [-6.0, -6.0]\nupper = [6.0, 6.0]\ncells = [200, 200]\n"
         "[inputs]\nlower = [-1.0, -1.0]\nupper = [1.0, 1.0]\npoints = [2, 2]\n"
         "[abstraction]\ntolerance = 1e-4\nmethod = \"" + method + "\"\n"
         "[spec]\nformula = \"F(p1 & (!p2 U p3))\"\n"
         "[spec.regions.p1]\nlower = [5.0, -1.0]\nupper = [6.0, 1.0]\n"
         "[spec.regions.p2]\nlower = [0.0, -5.0]\nupper = [1.0, 1.0]\n"
         "[spec.regions.p3]\nlower = [-4.0, -4.0]\nupper = [-2.0, -3.0]\n"
         "[[layers]]\nepsilon = 0.4\n[[layers]]\nepsilon = 0.2\n"
         "[similarity]\nD = [[1.0, 0.0], [0.0, 1.0]]\n"
         "[synthesis]\ntolerance = 1e-4\n";  // fewer sweeps: the arrays do not depend on it
}

std::int64_t status_bytes(const char* key) {
  std::ifstream status("/proc/self/status");
  std::string line;
  const std::string prefix = std::string(key) + ":";
  while (std::getline(status, line))
    if (line.rfind(prefix, 0) == 0) return std::stoll(line.substr(prefix.size())) * 1024;
  return -1;
}

// The bytes the labels hold while the DP runs, from the built structures themselves: every
// layer's offsets and successor states, the output points and the layer structure.
double held_label_bytes(const Synthesis& s, const Eigen::MatrixXd& outputs) {
  double bytes = static_cast<double>(outputs.size()) * sizeof(double);
  for (const EpsilonSuccessors& e : s.successors)
    bytes += static_cast<double>(e.offsets.capacity()) * sizeof(std::int64_t) +
             static_cast<double>(e.states.capacity()) * sizeof(std::int32_t);
  for (const auto& v : s.layers.cell_present) bytes += static_cast<double>(v.capacity());
  for (const auto& v : s.layers.state_present) bytes += static_cast<double>(v.capacity());
  for (const auto& v : s.layers.fixed_next) bytes += static_cast<double>(v.capacity());
  return bytes;
}

// The child: MLSR_DP_MEMORY_CHILD = "<problem file>|<0 or 1: policy steps forced>". It
// prepares the synthesis and its labels (everything but the DP), then measures the peak
// growth of one DP call and prints it with the estimate on one line.
TEST(DpMemoryChild, MeasureOneRun) {
  const char* spec = std::getenv("MLSR_DP_MEMORY_CHILD");
  if (!spec) GTEST_SKIP() << "run in a child process by DpMemory.EstimateBoundsTheMeasuredPeakInEveryMode";
  // Fixed thresholds: every large array is its own mapping, returned when freed, so that the
  // resident set before the DP holds nothing the DP could reuse.
  const std::string text = spec;
  const auto bar = text.find('|');
  ASSERT_NE(bar, std::string::npos);
  const bool policy = text.substr(bar + 1, 1) == "1";
  // "|default": glibc's own thresholds, and only the labels' growth is of interest.
  const bool default_malloc = text.find("|default") != std::string::npos;
  const Problem problem = load_problem(text.substr(0, bar));
  if (!default_malloc) {
    mallopt(M_MMAP_THRESHOLD, 64 * 1024);
    mallopt(M_TRIM_THRESHOLD, 64 * 1024);
  }

  Synthesis s = prepare_synthesis(problem);
  const Problem& gp = s.grid_problem;
  SynthesisOptions options;
  options.policy_steps = policy;
  const double labels_bound = dp_memory(dp_memory_input(s, gp.num_layers(), options, true)).labels;
  // The labels and δ as synthesize_layers forms them (no reduction, δ not overridden), and
  // the resident set they add (the centres freed, as there).
  const std::int64_t unlabelled = status_bytes("VmRSS");
  Eigen::MatrixXd centers(s.grid.num_cells, s.grid.dim());
  for (std::int64_t cell = 0; cell < s.grid.num_cells; ++cell) centers.row(cell) = s.grid.center(cell).transpose();
  const Eigen::MatrixXd outputs = centers * s.model.C.transpose();
  for (const auto& layer : gp.layers) s.successors.push_back(epsilon_successors(s.dfa, outputs, layer.epsilon, gp.regions));
  s.layers = make_layer_structure(gp, s.model, s.grid, s.dfa);
  centers.resize(0, 0);
  const std::int64_t labels_grown = status_bytes("VmRSS") - unlabelled;
  s.delta = quantify_layers(similarity_input(gp, s.model, s.grid, s.choice.method)).delta;

  RobustDpSettings dp;
  dp.tolerance = gp.synthesis_tolerance;
  dp.max_iterations = gp.max_iterations;
  dp.upper_bound = true;
  dp.policy_steps = policy;
  dp.row_cells = slab_row_cells(s.grid.cells);
  if (policy) {  // steps from the first slow stretch on (as tests/unit/test_robust_dp.cpp forces them)
    dp.policy_min_remaining = 0;
    dp.policy_start = 0.1;
  }
  const DpMemory estimate = dp_memory(dp_memory_input(s, gp.num_layers(), options, true));
  const double labels_real = held_label_bytes(s, outputs);

  const std::int64_t before = status_bytes("VmRSS");
  { std::ofstream("/proc/self/clear_refs") << "5"; }  // VmHWM ← VmRSS
  const std::int64_t reset = peak_resident_bytes();
  const RobustDpResult r = solve_robust_dp(s, s.layers, dp);
  const std::int64_t peak = peak_resident_bytes();
  std::printf("dp-memory-measurement before %lld reset %lld peak %lld estimate %.0f without %.0f policy_sweeps %lld "
              "upper %d sweeps %lld labels %.0f labels_real %.0f labels_bound %.0f labels_grown %lld labels_heap %.0f "
              "abstraction %.0f\n",
              static_cast<long long>(before), static_cast<long long>(reset), static_cast<long long>(peak),
              estimate.total(), estimate.without_policy_steps(), static_cast<long long>(r.policy_sweeps),
              r.upper_certified ? 1 : 0, static_cast<long long>(r.sweeps()), estimate.labels, labels_real, labels_bound,
              static_cast<long long>(labels_grown), estimate.labels_heap, estimate.abstraction);
}

// The child of the progress test: MLSR_PROGRESS_MEMORY_CHILD = "<problem file>". The DP as the
// synthesis runs it, then the peak growth of apply_progress_optimisation, printed with the
// estimate and the parts of it held before (the DP's result and upper values, labels,
// abstraction, stage cache).
TEST(DpMemoryChild, MeasureProgressOptimisation) {
  const char* spec = std::getenv("MLSR_PROGRESS_MEMORY_CHILD");
  if (!spec) GTEST_SKIP() << "run in a child process by DpMemory.ProgressOptimisationIsCounted";
  mallopt(M_MMAP_THRESHOLD, 64 * 1024);
  mallopt(M_TRIM_THRESHOLD, 64 * 1024);
  Synthesis s = prepare_synthesis(load_problem(spec));
  const Problem& gp = s.grid_problem;
  const Eigen::MatrixXd outputs = s.grid.centers() * s.model.C.transpose();
  for (const auto& layer : gp.layers) s.successors.push_back(epsilon_successors(s.dfa, outputs, layer.epsilon, gp.regions));
  s.layers = make_layer_structure(gp, s.model, s.grid, s.dfa);
  s.delta = quantify_layers(similarity_input(gp, s.model, s.grid, s.choice.method)).delta;
  RobustDpSettings dp;
  dp.tolerance = gp.synthesis_tolerance;
  dp.max_iterations = gp.max_iterations;
  dp.row_cells = slab_row_cells(s.grid.cells);
  s.dp = solve_robust_dp(s, s.layers, dp);
  const DpMemory estimate = dp_memory(dp_memory_input(s, gp.num_layers(), SynthesisOptions{}, true));
  const double held = estimate.result + estimate.upper_bound + estimate.labels + estimate.abstraction + estimate.stage_cache;
  const std::int64_t before = status_bytes("VmRSS");
  { std::ofstream("/proc/self/clear_refs") << "5"; }
  apply_progress_optimisation(s, dp, gp.progress_slack);
  const std::int64_t peak = peak_resident_bytes();
  std::printf("progress-memory-measurement before %lld peak %lld estimate %.0f held %.0f progress %.0f sweeps %lld\n",
              static_cast<long long>(before), static_cast<long long>(peak), estimate.total(), held, estimate.progress,
              static_cast<long long>(s.progress.sweeps + s.progress.evaluation_sweeps));
}

struct Measurement {
  long long before = 0, reset = 0, peak = 0, policy_sweeps = 0, sweeps = 0, labels_grown = 0;
  double estimate = 0, without = 0, labels = 0, labels_real = 0, labels_bound = 0, labels_heap = 0, abstraction = 0;
  int upper = 0;
};

Measurement measure(const std::string& dir, const std::string& method, bool policy, bool default_malloc = false) {
  const std::string path = dir + "/" + method + ".toml";
  test::write_file(path, measured_problem(method));
  const std::string self = std::filesystem::read_symlink("/proc/self/exe").string();
  const test::CommandResult r =
      test::run_command("MLSR_DP_MEMORY_CHILD='" + path + "|" + (policy ? "1" : "0") + (default_malloc ? "|default" : "") +
                        "' '" + self + "' --gtest_filter=DpMemoryChild.MeasureOneRun");
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  Measurement m;
  const auto at = r.out.find("dp-memory-measurement");
  EXPECT_NE(at, std::string::npos) << r.out << r.err;
  if (at == std::string::npos) return m;
  std::istringstream line(r.out.substr(at));
  std::string word;
  line >> word >> word >> m.before >> word >> m.reset >> word >> m.peak >> word >> m.estimate >> word >> m.without >>
      word >> m.policy_sweeps >> word >> m.upper >> word >> m.sweeps >> word >> m.labels >> word >> m.labels_real >>
      word >> m.labels_bound >> word >> m.labels_grown >> word >> m.labels_heap >> word >> m.abstraction;
  return m;
}

TEST(DpMemory, EstimateBoundsTheMeasuredPeakInEveryMode) {
#if defined(__SANITIZE_ADDRESS__)
  // Shadow memory, redzones and the free quarantine make the resident set another quantity.
  GTEST_SKIP() << "resident-set measurements do not apply under AddressSanitizer (scripts/sanitize.sh)";
#endif
  const std::string dir = test::make_temp_dir("dp_memory");
  for (const std::string method : {"exact", "separable", "snapped", "block"}) {
    for (const bool policy : {false, true}) {
      SCOPED_TRACE(method + (policy ? " with policy steps" : " without policy steps"));
      const Measurement m = measure(dir, method, policy);
      // The reset worked (else the peak would be that of the preparation).
      ASSERT_LE(m.reset, m.before + (1 << 20)) << "VmHWM was not reset by /proc/self/clear_refs";
      const double grown = static_cast<double>(m.peak - m.before);
      // The call allocates everything but the labels and the abstraction, which were built before it.
      const double call = m.estimate - m.labels - m.abstraction;
      EXPECT_GT(m.abstraction, 0.0) << "the abstraction held during the DP is part of the check";
      std::printf("%s, policy steps %s: DP grew the peak by %.1f MiB, estimate %.1f MiB (%.2f×, %.0f KiB more), %lld sweeps, "
                  "%lld policy sweeps; labels %.3f MiB (bound before they are built %.3f MiB, resident set grew by %.3f MiB)\n",
                  method.c_str(), policy ? "forced" : "off", grown / (1 << 20), call / (1 << 20), call / grown,
                  (call - grown) / 1024, m.sweeps, m.policy_sweeps, m.labels / (1 << 20), m.labels_bound / (1 << 20),
                  static_cast<double>(m.labels_grown) / (1 << 20));
      ASSERT_GT(grown, 8.0 * (1 << 20)) << "the DP should dominate the measurement noise";
      EXPECT_GE(call, grown);
      EXPECT_LE(call, 3.0 * grown);
      EXPECT_GT(m.labels_real, 0.0);
      EXPECT_EQ(m.labels - m.labels_heap, m.labels_real) << "built labels are counted by their own sizes";
      EXPECT_GE(m.labels_bound, m.labels);
      EXPECT_GE(m.labels, static_cast<double>(m.labels_grown)) << "the labels' construction left more resident";
      EXPECT_EQ(m.upper, 1) << "the interval check's arrays are part of the estimate";
      if (policy) {
        EXPECT_GT(m.policy_sweeps, 0) << "policy steps forced but none taken: the GMRES basis was not measured";
        EXPECT_GT(m.estimate, m.without);
      } else {
        EXPECT_EQ(m.policy_sweeps, 0);
        EXPECT_EQ(m.estimate, m.without);
      }
    }
  }
  // glibc's default thresholds put a layer's large temporaries in the heap, where they stay.
  const Measurement d = measure(dir, "exact", false, true);
  std::printf("default allocator: labels %.3f MiB, resident set grew by %.3f MiB over their construction\n",
              d.labels / (1 << 20), static_cast<double>(d.labels_grown) / (1 << 20));
  EXPECT_GE(d.labels, static_cast<double>(d.labels_grown)) << "the labels' construction left more resident";
  EXPECT_EQ(d.labels - d.labels_heap, d.labels_real);
  std::filesystem::remove_all(dir);
}

TEST(DpMemory, ProgressOptimisationIsCounted) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "resident-set measurements do not apply under AddressSanitizer (scripts/sanitize.sh)";
#endif
  const std::string dir = test::make_temp_dir("progress_memory");
  for (const std::string method : {"exact", "separable"}) {
    SCOPED_TRACE(method);
    const std::string text = measured_problem(method);
    const std::string path = dir + "/" + method + ".toml";
    test::write_file(path, text + "progress_slack = 1e-4\n");
    // Without the progress optimisation the estimate has no progress part.
    const Problem plain = parse_problem(text, "plain");
    const Synthesis without = prepare_synthesis(plain);
    EXPECT_EQ(dp_memory(dp_memory_input(without, plain.num_layers(), SynthesisOptions{}, true)).progress, 0.0);

    const std::string self = std::filesystem::read_symlink("/proc/self/exe").string();
    const test::CommandResult r = test::run_command("MLSR_PROGRESS_MEMORY_CHILD='" + path + "' '" + self +
                                                    "' --gtest_filter=DpMemoryChild.MeasureProgressOptimisation");
    ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
    const auto at = r.out.find("progress-memory-measurement");
    ASSERT_NE(at, std::string::npos) << r.out << r.err;
    std::istringstream line(r.out.substr(at));
    std::string word;
    long long before = 0, peak = 0, sweeps = 0;
    double estimate = 0, held = 0, progress = 0;
    line >> word >> word >> before >> word >> peak >> word >> estimate >> word >> held >> word >> progress >> word >> sweeps;
    const double grown = static_cast<double>(peak - before), allowed = estimate - held;
    std::printf("%s: the progress optimisation (%lld sweeps) grew the peak by %.1f MiB; the estimate allows %.1f MiB "
                "(%.2f×), of which its progress part %.1f MiB\n",
                method.c_str(), sweeps, grown / (1 << 20), allowed / (1 << 20), allowed / grown, progress / (1 << 20));
    EXPECT_GT(sweeps, 0);
    EXPECT_GT(progress, 0.0);
    ASSERT_GT(grown, 4.0 * (1 << 20)) << "the progress optimisation should dominate the measurement noise";
    EXPECT_GE(allowed, grown);
    EXPECT_LE(allowed, 4.0 * grown);
  }
  std::filesystem::remove_all(dir);
}

// carpark1d on 1000 cells, snapped: its abstraction is a few tens of KiB, below the DP, and
// the default rule takes policy steps there.
std::string carpark_1000(const std::string& dir) { return test::write_carpark_1000(dir); }

std::string gib(double bytes) {
  char text[64];
  std::snprintf(text, sizeof text, "%.17g", bytes / static_cast<double>(std::int64_t{1} << 30));
  return text;
}

TEST(DpMemory, PolicyStepsAreDroppedWhenOnlyTheirBasisDoesNotFit) {
  const std::string dir = test::make_temp_dir("dp_memory_limit");
  const std::string path = carpark_1000(dir);
  const Problem problem = load_problem(path);
  const Synthesis prepared = prepare_synthesis(problem);
  const DpMemory m = dp_memory(dp_memory_input(prepared, problem.num_layers(), SynthesisOptions{}, true));
  ASSERT_GT(m.policy_steps, 0.0);
  ASSERT_GT(static_cast<double>(prepared.snapped().bytes()), 0.0);
  ASSERT_LT(static_cast<double>(prepared.snapped().bytes()), 0.5 * m.without_policy_steps());
  const double between = 0.5 * (m.without_policy_steps() + m.total());

  // In process: without a limit the default rule takes policy steps; between the two
  // figures none, with the warning, and the same bound to the tolerance.
  const Synthesis free = synthesize(problem);
  ASSERT_GT(free.dp.policy_sweeps, 0) << "the problem must take policy steps for this test to mean anything";
  SynthesisOptions limited;
  limited.memory_limit_bytes = static_cast<std::int64_t>(between);
  const Synthesis s = synthesize(problem, limited);
  EXPECT_EQ(s.dp.policy_sweeps, 0);
  EXPECT_EQ(s.dp.policy_steps_accepted + s.dp.policy_steps_rejected, 0);
  EXPECT_TRUE(s.dp.certified);
  ASSERT_EQ(s.warnings.size(), 1u);
  EXPECT_NE(s.warnings[0].find("policy steps are off"), std::string::npos) << s.warnings[0];
  EXPECT_NE(s.warnings[0].find("above the memory limit of"), std::string::npos) << s.warnings[0];
  double worst = 0.0;
  for (size_t k = 0; k < s.dp.value.size(); ++k) worst = std::max(worst, std::abs(s.dp.value[k] - free.dp.value[k]));
  EXPECT_LE(worst, 1e-4);

  // The command line: the warning on stderr and in --json, no policy step, a policy file.
  const test::CommandResult ok =
      test::run_mlsr("synth " + path + " -o " + dir + "/ok.h5 --json --memory-limit " + gib(between));
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_NE(ok.err.find("mlsr: warning: policy steps are off"), std::string::npos) << ok.err;
  EXPECT_EQ(ok.err.find("mlsr: policy steps:"), std::string::npos) << ok.err;
  const nlohmann::json j = nlohmann::json::parse(ok.out);
  ASSERT_EQ(j["warnings"].size(), 1u) << ok.out;
  EXPECT_NE(j["warnings"][0].get<std::string>().find("policy steps are off"), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(dir + "/ok.h5"));
  // Without a limit the same command takes steps (the line above can fail).
  const test::CommandResult unlimited = test::run_mlsr("synth " + path + " -o " + dir + "/free.h5");
  ASSERT_EQ(unlimited.exit_code, 0) << unlimited.err;
  EXPECT_NE(unlimited.err.find("mlsr: policy steps:"), std::string::npos) << unlimited.err;

  // Below the DP without the steps: refused before the DP, nothing written.
  const test::CommandResult refused = test::run_mlsr("synth " + path + " -o " + dir + "/refused.h5 --memory-limit " +
                                                     gib(0.9 * m.without_policy_steps()));
  EXPECT_EQ(refused.exit_code, 1) << refused.err;
  EXPECT_NE(refused.err.find("the dynamic program needs about"), std::string::npos) << refused.err;
  EXPECT_NE(refused.err.find("1000 cells × 2 layers × 1 active DFA states"), std::string::npos) << refused.err;
  EXPECT_NE(refused.err.find("above the memory limit of"), std::string::npos) << refused.err;
  EXPECT_NE(refused.err.find("what would be accepted"), std::string::npos) << refused.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/refused.h5"));
  std::filesystem::remove_all(dir);
}

// The abstraction stays allocated while the DP runs: a limit above each of the two but
// below their sum is refused after the build, before the DP, naming both; nothing written.
TEST(DpMemory, AbstractionAndDpTogetherAreCheckedAgainstTheLimit) {
  const std::string dir = test::make_temp_dir("dp_memory_together");
  const std::string path = dir + "/exact.toml";
  test::write_file(path, measured_problem("exact"));
  const Problem problem = load_problem(path);
  const Synthesis prepared = prepare_synthesis(problem);
  const DpMemory m = dp_memory(dp_memory_input(prepared, problem.num_layers(), SynthesisOptions{}, true));
  const double abstraction = static_cast<double>(prepared.exact().bytes());
  ASSERT_EQ(m.abstraction, abstraction);
  const double dp_alone = m.without_policy_steps() - abstraction;
  // The builder refuses on its own bound of the abstraction: the limit must be above it too.
  const double built_bound = static_cast<double>(
      estimate_abstraction_size(prepared.grid, prepared.model, prepared.inputs.rows(), problem.truncation_tolerance)
          .bytes_bound);
  const double larger = std::max({abstraction, built_bound, dp_alone});
  std::printf("abstraction %.1f MiB (builder's bound %.1f MiB), DP %.1f MiB, together %.1f MiB\n", abstraction / (1 << 20),
              built_bound / (1 << 20), dp_alone / (1 << 20), m.without_policy_steps() / (1 << 20));
  ASSERT_LT(larger, 0.9 * m.without_policy_steps()) << "no limit lies above each and below the sum";
  const double between = 0.5 * (larger + m.without_policy_steps());
  const test::CommandResult refused =
      test::run_mlsr("synth " + path + " -o " + dir + "/refused.h5 --memory-limit " + gib(between));
  EXPECT_EQ(refused.exit_code, 1) << refused.err;
  EXPECT_NE(refused.err.find("the dynamic program and the abstraction it reads need about"), std::string::npos)
      << refused.err;
  EXPECT_NE(refused.err.find("the abstraction, held alongside"), std::string::npos) << refused.err;
  EXPECT_NE(refused.err.find("above the memory limit of"), std::string::npos) << refused.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/refused.h5"));
  // mlsr info says so before anything is built: the DP alone fits, with a bound of the
  // abstraction it may not, and that bound covers the built figure synth refused.
  const test::CommandResult info = test::run_mlsr("info " + path + " --json --memory-limit " + gib(between));
  ASSERT_EQ(info.exit_code, 0) << info.err;
  const nlohmann::json d = nlohmann::json::parse(info.out)["dp_memory"];
  EXPECT_TRUE(d["fits"].get<bool>()) << info.out;
  EXPECT_FALSE(d["fits_with_abstraction"].get<bool>()) << info.out;
  EXPECT_GE(d["bytes_with_abstraction_bound"].get<double>(), m.without_policy_steps()) << info.out;
  // Above the sum it runs (the line above can fail).
  const test::CommandResult ok =
      test::run_mlsr("synth " + path + " -o " + dir + "/ok.h5 --memory-limit " + gib(1.05 * m.total()));
  EXPECT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_TRUE(std::filesystem::exists(dir + "/ok.h5"));
  std::filesystem::remove_all(dir);
}

// A DP that cannot take policy steps (no cycle among the active DFA states: a bounded
// specification) does not count their GMRES basis, so no limit between the two figures
// can produce the "policy steps are off" warning there.
TEST(DpMemory, NoPolicyStepMemoryWhereStepsCannotRun) {
  const std::string dir = test::make_temp_dir("dp_memory_bounded");
  std::string text = test::read_file(carpark_1000(dir));
  const std::string formula_key = "formula = ";
  const size_t at = text.find(formula_key);
  ASSERT_NE(at, std::string::npos);
  const size_t end = text.find('\n', at);
  Problem cyclic = parse_problem(text, dir + "/cyclic.toml");
  text.replace(at, end - at, "formula = \"F[0,6] " + cyclic.regions.front().name + "\"");
  const Problem bounded = parse_problem(text, dir + "/bounded.toml");
  const DpMemory with_cycle = dp_memory(dp_memory_input(prepare_synthesis(cyclic), cyclic.num_layers(), SynthesisOptions{}, true));
  const DpMemory without = dp_memory(dp_memory_input(prepare_synthesis(bounded), bounded.num_layers(), SynthesisOptions{}, true));
  EXPECT_GT(with_cycle.policy_steps, 0.0);
  EXPECT_EQ(without.policy_steps, 0.0);
  std::filesystem::remove_all(dir);
}

// Three regions whose ε-balls meet two of them at once: a and b overlap, c lies 0.2 beyond b;
// a sequence formula so that one state has several successors there; three layers.
std::string labelled_problem() {
  return "name = \"labels\"\n"
         "[model]\nA = [[0.8, 0.0], [0.0, 0.8]]\nB = [[1.0, 0.0], [0.0, 1.0]]\nC = [[1.0, 0.0], [0.0, 1.0]]\n"
         "Bw = [[0.1, 0.0], [0.0, 0.1]]\n"
         "[state_space]\nlower = [-1.0, -1.0]\nupper = [5.0, 3.0]\ncells = [60, 40]\n"
         "[inputs]\nlower = [-0.5, -0.5]\nupper = [0.5, 0.5]\npoints = [2, 2]\n"
         "[abstraction]\ntolerance = 1e-4\nmethod = \"exact\"\n"
         "[spec]\nformula = \"F(a & F(b & F c))\"\n"
         "[spec.regions.a]\nlower = [0.0, 0.0]\nupper = [2.0, 2.0]\n"
         "[spec.regions.b]\nlower = [1.5, 0.0]\nupper = [3.0, 2.0]\n"
         "[spec.regions.c]\nlower = [3.2, 0.0]\nupper = [4.0, 2.0]\n"
         "[[layers]]\nepsilon = 0.6\n[[layers]]\nepsilon = 0.3\n[[layers]]\nepsilon = 0.15\n"
         "[similarity]\nD = [[1.0, 0.0], [0.0, 1.0]]\n"
         "[synthesis]\ntolerance = 1e-4\n";
}

// Before the labels exist the component bounds them; once built it is their own bytes (the
// successors of a ball that meets two regions included); successor_bound covers every cell
// of every layer and of a radius that reaches all regions at once.
TEST(DpMemory, LabelsAreBoundedBeforeAndCountedAfterTheyAreBuilt) {
  const Problem p = parse_problem(labelled_problem(), "labels.toml");
  const SynthesisOptions options;
  const Synthesis prepared = prepare_synthesis(p);
  const DpMemory before = dp_memory(dp_memory_input(prepared, p.num_layers(), options, true));
  const Synthesis s = synthesize(p);
  ASSERT_EQ(s.successors.size(), 3u);
  const DpMemory after = dp_memory(dp_memory_input(s, p.num_layers(), options, true));
  const std::int64_t cells = s.grid.num_cells;
  const int Q = s.dfa.num_states;
  // The oracle: the built structures' bytes, with the output points as synthesize_layers holds them.
  Eigen::MatrixXd outputs(cells, s.model.C.rows());
  const double real = held_label_bytes(s, outputs);
  EXPECT_EQ(after.labels - after.labels_heap, real);
  EXPECT_GE(before.labels, after.labels);
  EXPECT_EQ(before.total() - before.labels, after.total() - after.labels) << "only the labels' part changes";

  // The problem must have (cell, q) with three or more successors: balls meeting two regions.
  std::int64_t wide = 0, entries = 0, most = 0;
  for (const EpsilonSuccessors& e : s.successors) {
    entries += static_cast<std::int64_t>(e.states.size());
    for (std::int64_t cell = 0; cell < cells; ++cell) {
      std::int64_t here = 0;
      for (int q = 0; q < Q; ++q) {
        here += static_cast<std::int64_t>(e.at(cell, q).size());
        wide += e.at(cell, q).size() >= 3 ? 1 : 0;
      }
      most = std::max(most, here);
    }
  }
  ASSERT_GT(wide, 0) << "no ε-ball meets two regions: the test would not exercise the bound";
  ASSERT_GT(entries, 3 * cells * Q) << "no layer has more than one successor per cell and state on average";
  const std::int64_t bound = successor_bound(s.dfa, s.grid_problem.regions);
  EXPECT_GE(bound, most);
  EXPECT_LT(bound, static_cast<std::int64_t>(Q) * Q) << "the bound should be tighter than every state everywhere";
  // A radius that reaches every region from every cell.
  Eigen::MatrixXd centers(cells, 2);
  for (std::int64_t cell = 0; cell < cells; ++cell) centers.row(cell) = s.grid.center(cell).transpose();
  const EpsilonSuccessors all = epsilon_successors(s.dfa, centers, 10.0, s.grid_problem.regions);
  for (std::int64_t cell = 0; cell < cells; cell += 97) {
    std::int64_t here = 0;
    for (int q = 0; q < Q; ++q) here += static_cast<std::int64_t>(all.at(cell, q).size());
    EXPECT_LE(here, bound) << "cell " << cell;
  }
  std::printf("labels: %lld cells × %d DFA states × 3 layers, %lld successor states (bound %lld per cell, real "
              "at most %lld); bytes %.0f, bound before the build %.0f (%.2f×)\n",
              static_cast<long long>(cells), Q, static_cast<long long>(entries), static_cast<long long>(bound),
              static_cast<long long>(most), real, before.labels, before.labels / real);
  // The refusal names the component.
  EXPECT_NE(describe_dp_memory(after).find("ε-labels and layer structure"), std::string::npos);
}

// A small 2-D problem (diagonal A, so every mode applies) with the given method and sweep.
Problem sweep_problem(const std::string& method, const std::string& sweep) {
  return parse_problem(
      "[model]\nA = [[0.85, 0.0], [0.0, 0.7]]\nB = [[0.5, 0.0], [0.0, 0.4]]\nC = [[1.0, 0.0], [0.0, 1.0]]\n"
      "Bw = [[0.6, 0.0], [0.0, 0.45]]\n"
      "[state_space]\nlower = [-3.0, -2.0]\nupper = [3.0, 2.5]\ncells = [15, 11]\n"
      "[inputs]\nlower = [-1.0, -1.0]\nupper = [1.0, 1.0]\npoints = [3, 2]\n"
      "[abstraction]\ntolerance = 1e-9\nmethod = \"" + method + "\"\n"
      "[synthesis]\nsweep = \"" + sweep + "\"\n"
      "[spec]\nformula = \"!b U a\"\n[spec.regions.a]\nlower = [1.0, -0.5]\nupper = [2.5, 1.0]\n"
      "[spec.regions.b]\nlower = [-1.0, 1.2]\nupper = [0.5, 2.5]\n"
      "[[layers]]\nepsilon = 0.6\n[[layers]]\nepsilon = 0.3\n",
      "sweep_" + method + ".toml");
}

// The check before the build uses bounds of what the built abstraction gives: never below
// it (snapped: the extended grid bounds the convolution workspace), equal for one process in
// the exact and separable modes but for the abstraction, counted once built; policy steps, the interval check and extrapolation each
// count when on and nothing when off.
TEST(DpMemory, BoundBeforeTheBuildCoversTheBuiltSizes) {
  for (const std::string method : {"exact", "separable", "snapped", "block"}) {
    SCOPED_TRACE(method);
    const Problem p = parse_problem(measured_problem(method), "bounds_" + method + ".toml");
    const Synthesis s = prepare_synthesis(p);
    const SynthesisOptions options;
    const DpMemory before = dp_memory(dp_memory_input(s, p.num_layers(), options, false));
    const DpMemory built = dp_memory(dp_memory_input(s, p.num_layers(), options, true));
    EXPECT_EQ(built.slots, s.grid.num_cells * 2 * 2);
    if (method == "snapped") {
      EXPECT_GE(before.fast_buffers, built.fast_buffers);
      EXPECT_GE(built.fast_buffers, 2.0 * s.grid.num_cells * 4 * sizeof(double));  // ≥ the grid itself here
    } else {
      EXPECT_EQ(before.total(), built.total() - built.abstraction);
    }
    // The abstraction counts once built (the builder checks it on its own before).
    EXPECT_EQ(before.abstraction, 0.0);
    const std::int64_t held = method == "exact"       ? s.exact().bytes()
                              : method == "separable" ? s.separable().bytes()
                              : method == "block"     ? s.block().bytes()
                                                      : s.snapped().bytes();
    EXPECT_GT(held, 0);
    EXPECT_EQ(built.abstraction, static_cast<double>(held));
    if (method == "separable") {
      EXPECT_EQ(built.stage_cache, (s.separable().num_stage_groups + 1.0) * s.grid.num_cells * 4 * sizeof(double));
    } else if (method == "block") {
      // Its work arrays: the permuted values, two stage buffers and one per shared stage key
      // (2 × 2 inputs, B = I: the drive of block 2 is shared by 2 inputs each: 2 keys).
      EXPECT_EQ(built.stage_cache, static_cast<double>(s.block().work_bytes(4)));
      EXPECT_EQ(built.stage_cache, (3.0 + 2.0) * s.grid.num_cells * 4 * sizeof(double) + s.grid.num_cells * 8.0);
    } else {
      EXPECT_EQ(built.stage_cache, 0.0);
    }
    DpMemoryInput lean = dp_memory_input(s, p.num_layers(), options, true);
    lean.policy_steps = lean.upper_bound = lean.extrapolate = false;
    const DpMemory l = dp_memory(lean);
    EXPECT_EQ(l.policy_steps, 0.0);
    EXPECT_EQ(l.upper_bound, 0.0);
    EXPECT_LT(l.workspace, built.workspace);  // no saved state
    EXPECT_GT(built.policy_steps, 20.0 * built.slots * sizeof(double));  // the GMRES basis
  }
}

bool has_gauss_seidel_warning(const Synthesis& s) {
  for (const auto& w : s.warnings)
    if (w.find("sweep = \"gauss-seidel\" applies to the exact abstraction only") != std::string::npos) return true;
  return false;
}

TEST(GaussSeidelWarning, SaysSoWhereTheSweepIsNotUsed) {
  EXPECT_FALSE(has_gauss_seidel_warning(synthesize(sweep_problem("exact", "gauss-seidel"))));
  for (const std::string method : {"separable", "snapped"}) {
    const Synthesis s = synthesize(sweep_problem(method, "gauss-seidel"));
    EXPECT_TRUE(has_gauss_seidel_warning(s)) << method;
    EXPECT_FALSE(has_gauss_seidel_warning(synthesize(sweep_problem(method, "jacobi")))) << method;
    for (const auto& w : s.warnings) {
      if (w.find("gauss-seidel") == std::string::npos) continue;
      EXPECT_NE(w.find("the " + method + " mode (abstraction.method = \"" + method + "\") runs Jacobi sweeps"),
                std::string::npos)
          << w;
    }
  }
  // auto: the warning exactly when it chose a fast mode, naming the choice.
  const Synthesis a = synthesize(sweep_problem("auto", "gauss-seidel"));
  EXPECT_EQ(has_gauss_seidel_warning(a), a.choice.method != AbstractionMethod::exact);
  if (a.choice.method != AbstractionMethod::exact) {
    EXPECT_NE(a.warnings.back().find("chosen by abstraction.method = \"auto\""), std::string::npos) << a.warnings.back();
  }
}

TEST(GaussSeidelWarning, ReachesTheCommandLineAndJson) {
  const std::string dir = test::make_temp_dir("gauss_seidel_warning");
  std::string text = test::read_file(test::source_path("experiments/carpark1d.toml"));
  const std::string spec = "[spec]\n";
  ASSERT_NE(text.find(spec), std::string::npos);
  text.replace(text.find(spec), spec.size(), "[abstraction]\nmethod = \"snapped\"\n\n[spec]\n");
  const std::string synthesis = "[synthesis]\n";
  ASSERT_NE(text.find(synthesis), std::string::npos);
  text.replace(text.find(synthesis), synthesis.size(), "[synthesis]\nsweep = \"gauss-seidel\"\n");
  test::write_file(dir + "/p.toml", text);
  const test::CommandResult r = test::run_mlsr("synth " + dir + "/p.toml -o " + dir + "/p.h5 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("mlsr: warning: sweep = \"gauss-seidel\" applies to the exact abstraction only; the snapped mode"),
            std::string::npos)
      << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  bool found = false;
  for (const auto& w : j["warnings"]) found = found || w.get<std::string>().find("gauss-seidel") != std::string::npos;
  EXPECT_TRUE(found) << r.out;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace mlsr
