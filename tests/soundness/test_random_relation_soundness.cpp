// Soundness on random 2-D problems (SPEC §5, §6, §8, §15), by Monte Carlo with the maximal
// coupling: twelve problems from a fixed-seed std::mt19937_64 (box and ellipsoid relations, feedback
// none and optimised, A stable, slightly unstable up to |λ| = 1.1, rotating or sheared, unbounded
// and bounded formulas over random regions, one or two layers) are synthesised in-process and must
// verify: each state's checked bound — the bound within the file's horizon H, as the runs are H
// steps long — below its upper confidence limit and never above the bound on "eventually", exit
// rates not above δ_ij, no exit under a holding coupling, no input outside U. Random problems reach
// cases the hand-picked suites do not (infeasible pairs, unstable A without feedback); at least half
// must have an informative bound so the check is not vacuous, an inflated horizon bound must be
// flagged (power), and a short file horizon (H = 4) must be judged within it.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>

#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "support/verify_checks.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "verify/verifier.hpp"

namespace mlsr {
namespace {

constexpr std::uint64_t problem_seed = 20260417;
constexpr double state_extent = 3.0;  // X = [−3, 3]²

enum class AKind { stable, unstable, rotation, shear };

// The fixed part of each problem; the numbers are drawn.
struct CaseKind {
  const char* shape;  // [similarity] shape
  bool feedback;      // [interface] feedback = "optimised"
  AKind a;
  const char* formula;
  int layers;
};

constexpr CaseKind case_kinds[] = {
    {"box", false, AKind::stable, "!b U a", 1},
    {"ellipsoid", false, AKind::stable, "F a", 1},
    {"box", true, AKind::unstable, "!b U a", 1},
    {"ellipsoid", true, AKind::unstable, "F[0,6] a", 1},
    {"box", false, AKind::rotation, "!b U (a & X c)", 1},
    {"ellipsoid", false, AKind::shear, "!b U[0,8] a", 2},
    {"box", true, AKind::rotation, "F[0,6] a", 2},
    {"ellipsoid", false, AKind::unstable, "!b U a", 1},
    {"box", false, AKind::stable, "!b U[0,8] a", 2},
    {"ellipsoid", true, AKind::stable, "!b U (a & X c)", 2},
    {"box", true, AKind::shear, "F a", 1},
    {"ellipsoid", false, AKind::rotation, "F[0,6] a", 2},
};

// Uniform in [lo, hi) from the engine's bits (std::uniform_real_distribution is not specified
// bit for bit, so the problems would differ between standard libraries).
double uniform(std::mt19937_64& rng, double lo, double hi) {
  return lo + (hi - lo) * static_cast<double>(rng() >> 11) * 0x1.0p-53;
}
int uniform_int(std::mt19937_64& rng, int lo, int hi) {  // [lo, hi]
  return lo + static_cast<int>(rng() % static_cast<std::uint64_t>(hi - lo + 1));
}

struct Box2 {
  double lo[2], hi[2];
};

Box2 random_box(std::mt19937_64& rng, double min_side, double max_side) {
  Box2 b{};
  for (int k = 0; k < 2; ++k) {
    const double side = uniform(rng, min_side, max_side);
    b.lo[k] = uniform(rng, -state_extent, state_extent - side);
    b.hi[k] = b.lo[k] + side;
  }
  return b;
}

bool overlap(const Box2& a, const Box2& b) {
  for (int k = 0; k < 2; ++k)
    if (a.hi[k] <= b.lo[k] || b.hi[k] <= a.lo[k]) return false;
  return true;
}

Eigen::Matrix2d random_A(std::mt19937_64& rng, AKind kind) {
  Eigen::Matrix2d A = Eigen::Matrix2d::Zero();
  switch (kind) {
    case AKind::stable:
      A(0, 0) = uniform(rng, 0.6, 0.9);
      A(1, 1) = uniform(rng, 0.6, 0.9);
      break;
    case AKind::unstable:  // slightly open-loop unstable
      A(0, 0) = uniform(rng, 1.0, 1.1);
      A(1, 1) = uniform(rng, 0.9, 1.08);
      break;
    case AKind::rotation: {  // complex eigenvalues ρ e^{±iθ}
      const double rho = uniform(rng, 0.8, 1.05), theta = uniform(rng, 0.1, 0.35);
      A << rho * std::cos(theta), -rho * std::sin(theta), rho * std::sin(theta), rho * std::cos(theta);
      break;
    }
    case AKind::shear:  // non-normal: real eigenvalues, off-diagonal coupling
      A << uniform(rng, 0.7, 1.0), uniform(rng, 0.15, 0.35), 0.0, uniform(rng, 0.6, 0.95);
      break;
  }
  return A;
}

double spectral_radius(const Eigen::Matrix2d& A) {
  return Eigen::EigenSolver<Eigen::Matrix2d>(A).eigenvalues().cwiseAbs().maxCoeff();
}

struct RandomProblem {
  std::string name, text;
  const CaseKind* kind = nullptr;
  double rho = 0.0;
};

std::string fmt(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", x);
  return b;
}
std::string region_text(const char* name, const Box2& b) {
  return std::string("[spec.regions.") + name + "]\nlower = [" + fmt(b.lo[0]) + ", " + fmt(b.lo[1]) + "]\nupper = [" +
         fmt(b.hi[0]) + ", " + fmt(b.hi[1]) + "]\n";
}

RandomProblem random_problem(std::mt19937_64& rng, int index, const CaseKind& kind) {
  RandomProblem p;
  p.kind = &kind;
  p.name = "random" + std::to_string(index);
  const Eigen::Matrix2d A = random_A(rng, kind.a);
  p.rho = spectral_radius(A);
  const double bw0 = uniform(rng, 0.15, 0.3), bw1 = uniform(rng, 0.15, 0.3);
  const int cells0 = uniform_int(rng, 20, 32), cells1 = uniform_int(rng, 20, 32);
  const int points = rng() % 2 ? 7 : 5;
  const Box2 a = random_box(rng, 1.6, 2.6);
  Box2 b = random_box(rng, 0.8, 1.6);
  for (int tries = 0; tries < 100 && overlap(a, b); ++tries) b = random_box(rng, 0.8, 1.6);
  // c next to a (reachable in one step from it: |u| ≤ 0.6, B = I).
  Box2 c = a;
  for (int k = 0; k < 2; ++k) {
    const double shift = uniform(rng, -0.4, 0.4);
    c.lo[k] = std::clamp(a.lo[k] + shift, -state_extent, state_extent - 1.2);
    c.hi[k] = std::clamp(a.hi[k] + shift, c.lo[k] + 1.2, state_extent);
  }
  const double eps1 = uniform(rng, 0.3, 0.5), eps2 = eps1 * uniform(rng, 0.55, 0.75);

  std::string t = "name = \"" + p.name + "\"\n[model]\n";
  t += "A = [[" + fmt(A(0, 0)) + ", " + fmt(A(0, 1)) + "], [" + fmt(A(1, 0)) + ", " + fmt(A(1, 1)) + "]]\n";
  t += "B = [[1.0, 0.0], [0.0, 1.0]]\nC = [[1.0, 0.0], [0.0, 1.0]]\n";
  t += "Bw = [[" + fmt(bw0) + ", 0.0], [0.0, " + fmt(bw1) + "]]\n";
  t += "[state_space]\nlower = [-3.0, -3.0]\nupper = [3.0, 3.0]\ncells = [" + std::to_string(cells0) + ", " +
       std::to_string(cells1) + "]\n";
  t += "[inputs]\nlower = [-0.6, -0.6]\nupper = [0.6, 0.6]\npoints = [" + std::to_string(points) + ", " +
       std::to_string(points) + "]\n";
  t += "[abstraction]\ntolerance = 1e-9\nmethod = \"exact\"\n";
  t += std::string("[spec]\nformula = \"") + kind.formula + "\"\n";
  t += region_text("a", a);  // b and c only where the formula names them (the letters of the list above)
  if (std::string(kind.formula).find('b') != std::string::npos) t += region_text("b", b);
  if (std::string(kind.formula).find('c') != std::string::npos) t += region_text("c", c);
  t += "[[layers]]\nepsilon = " + fmt(eps1) + "\n";
  if (kind.layers == 2) t += "[[layers]]\nepsilon = " + fmt(eps2) + "\n";
  t += std::string("[similarity]\nshape = \"") + kind.shape + "\"\n";
  if (kind.feedback) t += "[interface]\nfeedback = \"optimised\"\nmargin = [0.2, 0.2]\n";
  p.text = t;
  return p;
}

std::vector<RandomProblem> random_problems() {
  std::mt19937_64 rng(problem_seed);
  std::vector<RandomProblem> problems;
  int index = 0;
  for (const CaseKind& kind : case_kinds) problems.push_back(random_problem(rng, index++, kind));
  return problems;
}

// 1000 runs of 1000 steps (the file's default horizon) from every 17th cell centre inside X
// (17 divides no row length 20–32, so the states spread over both axes).
VerifyOptions options(size_t problem) {
  VerifyOptions o = test::soundness_verify_options(17, 20260418 + problem, 1000);
  o.samples = 1000;
  return o;
}

std::string delta_text(const Eigen::MatrixXd& delta) {
  std::string d;
  for (Eigen::Index i = 0; i < delta.rows(); ++i)
    for (Eigen::Index j = 0; j < delta.cols(); ++j) {
      if (!d.empty()) d.push_back(' ');
      d.append(fmt(delta(i, j)));
    }
  return d;
}

// A bound the runs could refute: strictly between 0 and 1.
bool informative(double bound) { return bound > 0.0 && bound < 1.0; }

struct Solved {
  PolicyTable table;
  VerifyResult result;
  double seconds = 0.0;
};

Solved solve_and_verify(const RandomProblem& p, size_t index) {
  const auto start = std::chrono::steady_clock::now();
  Solved s;
  s.table = make_policy_table(synthesize(parse_problem(p.text, p.name + ".toml")));
  s.result = verify_policy(s.table, options(index));
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return s;
}

// The largest bound and bound within H over the cell centres that do not start accepting (those
// are 1 by definition), and the largest amount by which the horizon lowers a bound.
struct BoundSummary {
  double bound = 0.0, horizon_bound = 0.0, horizon_cut = 0.0;
};
BoundSummary summarize_bounds(const PolicyTable& t) {
  BoundSummary b;
  for (size_t c = 0; c < t.initial_lower_bound.size(); ++c) {
    const std::int32_t q = t.initial_dfa_state[c];
    if (q < 0 || t.dfa.accepting[static_cast<size_t>(q)]) continue;
    b.bound = std::max(b.bound, t.initial_lower_bound[c]);
    if (c < t.initial_horizon_bound.size()) {
      b.horizon_bound = std::max(b.horizon_bound, t.initial_horizon_bound[c]);
      b.horizon_cut = std::max(b.horizon_cut, t.initial_lower_bound[c] - t.initial_horizon_bound[c]);
    }
  }
  return b;
}

void expect_sound(const PolicyTable& t, const VerifyResult& r, const std::string& name) {
  EXPECT_TRUE(r.pass) << name;
  EXPECT_TRUE(r.coupling_sound) << name;
  EXPECT_TRUE(r.inputs_sound) << name;
  EXPECT_EQ(r.exits.input_violations, 0) << name;
  EXPECT_EQ(t.horizon, 1000) << name << ": the bound within the verifier's default horizon is stored";
  EXPECT_EQ(r.checked_horizon, t.horizon) << name << ": runs of H steps are judged against the bound within H";
  test::expect_states_pass(r, name);
  test::expect_sound_verification(t, r, name);
  for (const auto& st : r.states) {
    EXPECT_LE(st.checked_bound, st.lower_bound + 1e-12) << name << ": x0 = (" << st.x0(0) << ", " << st.x0(1) << ")";
    EXPECT_EQ(st.checked_bound, st.horizon_bound) << name;
  }
  ASSERT_EQ(t.horizon_value.size(), t.value.size()) << name;
  for (size_t k = 0; k < t.value.size(); ++k)
    ASSERT_LE(t.horizon_value[k], t.value[k] + 1e-12) << name << ": slot " << k;
  ASSERT_EQ(t.initial_horizon_bound.size(), t.initial_lower_bound.size()) << name;
  for (size_t c = 0; c < t.initial_lower_bound.size(); ++c)
    ASSERT_LE(t.initial_horizon_bound[c], t.initial_lower_bound[c] + 1e-12) << name << ": cell " << c;
}

TEST(RandomRelationSoundness, EveryRandomProblemVerifies) {
  const std::vector<RandomProblem> problems = random_problems();
  int with_positive_bound = 0;
  for (size_t k = 0; k < problems.size(); ++k) {
    const RandomProblem& p = problems[k];
    SCOPED_TRACE(p.text);
    const Solved s = solve_and_verify(p, k);
    const PolicyTable& t = s.table;
    const VerifyResult& r = s.result;
    const BoundSummary b = summarize_bounds(t);
    int checked = 0;
    double gap = 0.0;  // largest empirical − checked bound
    for (const auto& st : r.states)
      if (informative(st.checked_bound)) {
        ++checked;
        gap = std::max(gap, st.empirical - st.checked_bound);
      }
    if (checked > 0) ++with_positive_bound;
    std::printf("%-8s %-9s %-9s ρ(A) %.3f  %-15s L %d  δ [%s]  max bound %.4f  max horizon bound %.4f (cut %.2g)  "
                "%d/%zu states informative, empirical − bound ≤ %.3f  %s  %.2f s\n",
                p.name.c_str(), p.kind->shape, p.kind->feedback ? "optimised" : "none", p.rho, p.kind->formula,
                t.num_layers(), delta_text(t.delta).c_str(), b.bound, b.horizon_bound, b.horizon_cut, checked,
                r.states.size(), gap, r.pass ? "PASS" : "FAIL", s.seconds);
    expect_sound(t, r, p.name);
  }
  std::printf("%d of %zu problems with an informative bound at a verified state\n", with_positive_bound,
              problems.size());
  EXPECT_GE(2 * with_positive_bound, static_cast<int>(problems.size())) << "the check must not be vacuous";
}

// Power: the bound within H raised above what the runs achieve (every horizon_value and
// initial_horizon_bound set to min(1, 3 v + 0.2), in memory) is flagged by the verifier — the
// bound within H is the one it judges. On every problem with an informative bound; at least one
// state must fail whose honest bound was informative (not only a bound 0 raised to 0.2).
TEST(RandomRelationSoundness, AnInflatedHorizonBoundIsFlagged) {
  const std::vector<RandomProblem> problems = random_problems();
  int tested = 0, flagged = 0, informative_failures = 0;
  for (size_t k = 0; k < problems.size(); ++k) {
    const RandomProblem& p = problems[k];
    SCOPED_TRACE(p.text);
    const Solved s = solve_and_verify(p, k);
    const VerifyResult& honest = s.result;
    if (std::none_of(honest.states.begin(), honest.states.end(),
                     [](const InitialStateResult& st) { return informative(st.checked_bound); }))
      continue;
    ASSERT_TRUE(honest.pass) << p.name;
    PolicyTable inflated = s.table;
    for (auto* v : {&inflated.horizon_value, &inflated.initial_horizon_bound})
      for (double& x : *v) x = std::min(1.0, 3.0 * x + 0.2);
    const VerifyResult r = verify_policy(inflated, options(k));
    ASSERT_EQ(r.states.size(), honest.states.size());
    int failed = 0, failed_informative = 0;
    for (size_t i = 0; i < r.states.size(); ++i) {
      EXPECT_LE(r.states[i].checked_bound, std::min(1.0, 3.0 * honest.states[i].checked_bound + 0.2) + 1e-12);
      if (r.states[i].pass) continue;
      ++failed;
      if (informative(honest.states[i].checked_bound)) ++failed_informative;
    }
    std::printf("%s, horizon bound inflated: %d of %zu states fail (%d with an informative bound): %s\n",
                p.name.c_str(), failed, r.states.size(), failed_informative, r.pass ? "PASS" : "FAIL");
    ++tested;
    flagged += r.pass ? 0 : 1;
    informative_failures += failed_informative;
    EXPECT_EQ(r.checked_horizon, s.table.horizon) << p.name;
    EXPECT_EQ(r.pass, r.states_pass) << p.name << ": only the states' judgement changes";
    // The runs are the same (same seed, same policy): only the judged bound changed.
    EXPECT_EQ(r.exits.total_steps, honest.exits.total_steps) << p.name;
  }
  EXPECT_GE(tested, 1) << "no problem with an informative bound";
  EXPECT_GE(2 * flagged, tested) << "most inflated bounds must be caught";
  EXPECT_GE(informative_failures, 1);
}

// The same problems with the unbounded formulas and a file horizon of 4 steps ([verify] horizon),
// verified with runs of 4 steps: the stored bound within H is then well below the bound on
// "eventually" and is what the runs are judged against; it must hold, and at some states the bound
// on "eventually" is above what 4-step runs achieve (the case the bound within H is for).
TEST(RandomRelationSoundness, AShortFileHorizonIsJudgedWithinIt) {
  constexpr int H = 4;
  const std::vector<RandomProblem> problems = random_problems();
  int tested = 0, cut = 0, eventually_refuted = 0;
  for (size_t k = 0; k < problems.size(); ++k) {
    RandomProblem p = problems[k];
    if (std::string(p.kind->formula).find('[') != std::string::npos) continue;  // bounded: decided in ≤ 8 steps
    p.text += "[verify]\nhorizon = " + std::to_string(H) + "\n";
    SCOPED_TRACE(p.text);
    const PolicyTable t = make_policy_table(synthesize(parse_problem(p.text, p.name + ".toml")));
    VerifyOptions o = options(k);
    o.horizon = H;
    const VerifyResult r = verify_policy(t, o);
    ASSERT_EQ(t.horizon, H) << p.name;
    EXPECT_LE(t.horizon_sweeps, 2 * H) << p.name;  // the undecided probability's sweeps, then the value's
    EXPECT_EQ(r.checked_horizon, H) << p.name;
    EXPECT_TRUE(r.pass) << p.name;
    EXPECT_TRUE(r.coupling_sound) << p.name;
    EXPECT_TRUE(r.inputs_sound) << p.name;
    test::expect_states_pass(r, p.name);
    test::expect_sound_verification(t, r, p.name);
    int lowered = 0, refuted = 0;
    for (const auto& st : r.states) {
      EXPECT_LE(st.checked_bound, st.lower_bound + 1e-12) << p.name;
      if (st.checked_bound < st.lower_bound - 1e-3) ++lowered;
      if (st.lower_bound > st.interval.high) ++refuted;
    }
    std::printf("%s with H = %d: %zu states, %d with the bound within H below the bound, %d whose bound on "
                "\"eventually\" is above the upper confidence limit of %d-step runs: %s\n",
                p.name.c_str(), H, r.states.size(), lowered, refuted, H, r.pass ? "PASS" : "FAIL");
    ++tested;
    cut += lowered;
    eventually_refuted += refuted;
  }
  EXPECT_GE(tested, 6);
  EXPECT_GT(cut, 0) << "the horizon must lower some bound";
  EXPECT_GT(eventually_refuted, 0) << "the bound on \"eventually\" must be uncheckable somewhere";
}

}  // namespace
}  // namespace mlsr
