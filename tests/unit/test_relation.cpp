// The relation value (common/spec/relation.hpp, SPEC §15): gauges, the one membership rule, the
// output condition, the output sets of the ε-labels (the box's letters against a brute-force
// oracle; in 1-D exactly the ball's) and the input excursion against sampled maxima.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>

#include "common/logic/epsilon_labels.hpp"
#include "common/core/error.hpp"
#include "common/spec/relation.hpp"

namespace mlsr {
namespace {

TEST(Relation, GaugesOfEllipsoidAndBox) {
  Eigen::MatrixXd D(2, 2);
  D << 2.0, 0.5, 0.5, 1.0;
  const ErrorSet ellipsoid = ErrorSet::ellipsoid(D);
  const Eigen::Vector2d e(0.3, -0.7);
  EXPECT_NEAR(gauge_squared(ellipsoid, Eigen::VectorXd(e)), e.dot(D * e), 1e-15);
  EXPECT_NEAR(gauge_squared(ellipsoid, e.data()), e.dot(D * e), 1e-15);
  const ErrorSet box = ErrorSet::box_set(Eigen::Vector2d(0.5, 2.0));
  EXPECT_DOUBLE_EQ(gauge_squared(box, e.data()), std::pow(0.3 / 0.5, 2));  // max(0.36, 0.1225)
  EXPECT_THROW(ErrorSet::box_set(Eigen::Vector2d(1.0, 0.0)), Error);
  EXPECT_THROW(ErrorSet::box_set(Eigen::Vector2d(1.0, -1.0)), Error);
}

TEST(Relation, OneMembershipRuleForEveryShape) {
  const ErrorSet box = ErrorSet::box_set(Eigen::Vector2d(0.5, 2.0));
  const ErrorSet ball = ErrorSet::ellipsoid(Eigen::Matrix2d::Identity());
  for (const ErrorSet* set : {&box, &ball}) {
    const double eps = 0.3;
    EXPECT_TRUE(within(*set, eps * eps, eps, 0.0));                  // the boundary belongs
    EXPECT_TRUE(within(*set, eps * eps * (1.0 + 5e-13), eps, 0.0));  // rounding of the gauge
    EXPECT_FALSE(within(*set, eps * eps * (1.0 + 1e-9), eps, 0.0));  // a real excursion
    // ε = 0 (an exact relation): an error of rounding size is in, a real one is out.
    EXPECT_TRUE(within(*set, 1e-22, 0.0, 10.0));
    EXPECT_FALSE(within(*set, 1e-12, 0.0, 10.0));
  }
  // A box point: inside iff every axis is.
  const double eps = 2.0;
  EXPECT_TRUE(within(box, gauge_squared(box, Eigen::VectorXd(Eigen::Vector2d(1.0, -4.0))), eps, 0.0));
  EXPECT_FALSE(within(box, gauge_squared(box, Eigen::VectorXd(Eigen::Vector2d(1.0 + 1e-6, 0.0))), eps, 0.0));
  EXPECT_FALSE(within(box, gauge_squared(box, Eigen::VectorXd(Eigen::Vector2d(0.0, 4.0 + 1e-6))), eps, 0.0));
}

TEST(Relation, OutputConditionOfEachShape) {
  Eigen::MatrixXd C(1, 2);
  C << 1.0, -0.5;
  EXPECT_DOUBLE_EQ(output_condition_ratio(C, ErrorSet::box_set(Eigen::Vector2d(0.5, 1.0))), 1.0);
  EXPECT_TRUE(satisfies_output_condition(1.0));
  EXPECT_FALSE(satisfies_output_condition(1.0 + 1e-9));
  // The ellipsoid: λ_max(CᵀC, D); D = CᵀC + I gives < 1, D = CᵀC/2 + tiny gives ≈ 2.
  const Eigen::MatrixXd CtC = C.transpose() * C;
  EXPECT_LT(output_condition_ratio(C, Eigen::MatrixXd(CtC + Eigen::MatrixXd::Identity(2, 2))), 1.0);
  EXPECT_NEAR(output_condition_ratio(C, Eigen::MatrixXd(0.5 * CtC + 1e-9 * Eigen::MatrixXd::Identity(2, 2))), 2.0, 1e-6);
  // The box's output set is exactly C(εS)'s bounding box: sample the vertices.
  const ErrorSet box = ErrorSet::box_set(Eigen::Vector2d(0.5, 1.0));
  const OutputSet out = output_set(box, C, 0.4);
  ASSERT_TRUE(out.is_box);
  double widest = 0.0;
  for (const double a : {-1.0, 1.0})
    for (const double b : {-1.0, 1.0}) widest = std::max(widest, std::abs((C * Eigen::Vector2d(0.2 * a, 0.4 * b))(0)));
  EXPECT_GE(out.radii(0), widest);
  EXPECT_LE(out.radii(0), widest * (1.0 + 1e-12));
  EXPECT_EQ(output_set(ErrorSet::ellipsoid(CtC + Eigen::MatrixXd::Identity(2, 2)), C, 0.4).radius, 0.4);
  EXPECT_DOUBLE_EQ(enlarged(out, 0.1).radii(0), out.radii(0) + 0.1);
}

TEST(Relation, InputExcursionIsTheMaximumOverTheSet) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd G = Eigen::MatrixXd::Random(3, 3);
  const Eigen::MatrixXd D = G * G.transpose() + 0.5 * Eigen::MatrixXd::Identity(3, 3);
  const Eigen::RowVector3d k(0.7, -1.2, 0.3);
  const double eps = 0.8;
  const ErrorSet ellipsoid = ErrorSet::ellipsoid(D);
  const double bound = input_excursion(ellipsoid, eps, k);
  const Eigen::LLT<Eigen::MatrixXd> llt(D);
  double sampled = 0.0;
  for (int s = 0; s < 20000; ++s) {
    Eigen::Vector3d z(normal(rng), normal(rng), normal(rng));
    z *= eps / z.norm();
    const Eigen::Vector3d e = llt.matrixU().solve(z);  // eᵀDe = ε²
    sampled = std::max(sampled, std::abs(k.dot(e)));
  }
  EXPECT_LE(sampled, bound * (1.0 + 1e-12));
  EXPECT_GT(sampled, 0.99 * bound);
  const ErrorSet box = ErrorSet::box_set(Eigen::Vector3d(0.5, 0.1, 2.0));
  double vertex = 0.0;
  for (int v = 0; v < 8; ++v) {
    const Eigen::Vector3d e(v & 1 ? 0.5 : -0.5, v & 2 ? 0.1 : -0.1, v & 4 ? 2.0 : -2.0);
    vertex = std::max(vertex, std::abs(k.dot(eps * e)));
  }
  EXPECT_NEAR(input_excursion(box, eps, k), vertex, 1e-14);
}

std::vector<Region> carpark_regions() {
  return {{"p1", Box{Eigen::VectorXd::Constant(1, 5.0), Eigen::VectorXd::Constant(1, 6.0)}},
          {"p2", Box{Eigen::VectorXd::Constant(1, 6.0), Eigen::VectorXd::Constant(1, 10.0)}}};
}

TEST(Relation, BoxLettersEqualBallLettersInOneDimension) {
  const auto regions = carpark_regions();
  for (int c = -200; c <= 200; ++c)
    for (const double radius : {0.0, 0.05, 0.1984, 0.5, 1.0, 4.5}) {
      const Eigen::VectorXd center = Eigen::VectorXd::Constant(1, 0.05 * c);
      EXPECT_EQ(letters_in_box(center, Eigen::VectorXd::Constant(1, radius), regions),
                letters_in_ball(center, radius, regions))
          << "centre " << center(0) << ", radius " << radius;
    }
}

// Oracle: the letters of a fine lattice of the box, its faces and corners included (the
// region boundaries are on the lattice, so the letters found are exactly the box's).
std::set<std::uint32_t> sampled_box_letters(const Eigen::Vector2d& c, const Eigen::Vector2d& r,
                                            const std::vector<Region>& regions) {
  std::set<std::uint32_t> letters;
  const int steps = 40;
  for (int a = 0; a <= steps; ++a)
    for (int b = 0; b <= steps; ++b) {
      const Eigen::VectorXd y = Eigen::Vector2d(c(0) - r(0) + 2.0 * r(0) * a / steps, c(1) - r(1) + 2.0 * r(1) * b / steps);
      letters.insert(letter_at(y, regions));
    }
  return letters;
}

TEST(Relation, BoxLettersAreExactForBoxRegionsIn2D) {
  // Overlapping regions with boundaries on multiples of 0.25; box centres and radii on the same lattice.
  std::vector<Region> regions = {
      {"a", Box{Eigen::Vector2d(0.0, 0.0), Eigen::Vector2d(1.0, 1.0)}},
      {"b", Box{Eigen::Vector2d(0.5, 0.75), Eigen::Vector2d(2.0, 1.5)}},
      {"c", Box{Eigen::Vector2d(-1.0, 0.25), Eigen::Vector2d(0.25, 0.5)}}};
  int checked = 0, differs_from_ball = 0;
  for (int x = -8; x <= 10; ++x)
    for (int y = -4; y <= 8; ++y)
      for (const Eigen::Vector2d& r : {Eigen::Vector2d(0.25, 0.5), Eigen::Vector2d(0.5, 0.25), Eigen::Vector2d(0.0, 0.75)}) {
        const Eigen::Vector2d c(0.25 * x, 0.25 * y);
        const auto computed = letters_in_box(c, r, regions);
        const auto oracle = sampled_box_letters(c, r, regions);
        EXPECT_EQ(std::set<std::uint32_t>(computed.begin(), computed.end()), oracle)
            << "centre (" << c.transpose() << "), radii (" << r.transpose() << ")";
        ++checked;
        if (computed != letters_in_ball(c, r.maxCoeff(), regions)) ++differs_from_ball;
      }
  EXPECT_GT(checked, 500);
  EXPECT_GT(differs_from_ball, 0);  // the box is not the ball: the test can tell them apart
}

TEST(Relation, EpsilonSuccessorsOfABallOutputSetAreTheRadiusOnes) {
  Dfa dfa;
  dfa.ap = {"p1", "p2"};
  dfa.num_states = 3;
  dfa.initial = 0;
  // q0: p1 → 1 (accept), p2 (without p1) → 2 (sink), else stay.
  dfa.transitions = {0, 1, 2, 1, 1, 1, 1, 1, 2, 2, 2, 2};
  dfa.accepting = {0, 1, 0};
  dfa.sink = {0, 0, 1};
  Eigen::MatrixXd outputs(200, 1);
  for (int k = 0; k < 200; ++k) outputs(k, 0) = -10.0 + 0.1 * (k + 0.5);
  OutputSet ball;
  ball.radius = 0.1984;
  const auto a = epsilon_successors(dfa, outputs, 0.1984, carpark_regions());
  const auto b = epsilon_successors(dfa, outputs, ball, carpark_regions());
  EXPECT_EQ(a.offsets, b.offsets);
  EXPECT_EQ(a.states, b.states);
  OutputSet box;
  box.is_box = true;
  box.radii = Eigen::VectorXd::Constant(1, 0.1984);
  const auto c = epsilon_successors(dfa, outputs, box, carpark_regions());
  EXPECT_EQ(a.offsets, c.offsets);
  EXPECT_EQ(a.states, c.states);
  box.radii = Eigen::VectorXd::Constant(2, 0.1);
  EXPECT_THROW(epsilon_successors(dfa, outputs, box, carpark_regions()), Error);
}

}  // namespace
}  // namespace mlsr
