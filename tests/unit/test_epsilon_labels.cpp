// Labels and ε-labels (SPEC §4) against dense sampling of the ball: the sampled
// letters are always a subset of the computed ones (soundness), and equal to
// them for non-overlapping boxes, in 1-D and 2-D, including balls that touch or
// exactly fit region boundaries; radius 0 gives exactly {L(ŷ)}; Q⁺_ε follows.
#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/logic/dfa.hpp"
#include "common/logic/epsilon_labels.hpp"
#include "common/core/error.hpp"

namespace mlsr {
namespace {

// "r<k>" built by appending: `"r" + std::to_string(k)` inserts at the front, which GCC 12
// reports as a false -Wrestrict overlap at -O3.
std::string region_name(std::size_t k) {
  std::string name = "r";
  name += std::to_string(k);
  return name;
}

using Letters = std::vector<std::uint32_t>;

Eigen::VectorXd vec(std::initializer_list<double> values) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(values.size()));
  Eigen::Index i = 0;
  for (double x : values) v[i++] = x;
  return v;
}

Region region(const std::string& name, Eigen::VectorXd lower, Eigen::VectorXd upper) {
  return Region{name, Box{std::move(lower), std::move(upper)}};
}

std::vector<Region> carpark_regions() {
  return {region("p1", vec({5.0}), vec({6.0})), region("p2", vec({6.0}), vec({10.0}))};
}

// The test's own labelling: bit k iff y lies in box k (closed), written out.
std::uint32_t label(const Eigen::VectorXd& y, const std::vector<Region>& regions) {
  std::uint32_t letter = 0;
  for (std::size_t k = 0; k < regions.size(); ++k) {
    bool inside = true;
    for (Eigen::Index d = 0; d < y.size(); ++d)
      inside = inside && regions[k].box.lower[d] <= y[d] && y[d] <= regions[k].box.upper[d];
    if (inside) letter |= 1U << k;
  }
  return letter;
}

// Letters of many points of the closed ball: a dense grid, the circle, the axis
// extremes, and for every box and pair of boxes the point of their intersection
// nearest to the centre (so that touching contacts are not missed).
Letters sampled_letters(const Eigen::VectorXd& c, double r, const std::vector<Region>& regions,
                        int density = 400) {
  std::set<std::uint32_t> found;
  const Eigen::Index dim = c.size();
  auto add = [&](const Eigen::VectorXd& y) {
    if ((y - c).squaredNorm() <= r * r) found.insert(label(y, regions));
  };
  add(c);
  for (Eigen::Index d = 0; d < dim; ++d)
    for (double sign : {-1.0, 1.0}) {
      Eigen::VectorXd y = c;
      y[d] += sign * r;
      add(y);
    }
  if (dim == 1) {
    for (int k = -density; k <= density; ++k) add(c + vec({r * k / density}));
  } else if (dim == 2) {
    const int n = density / 4;
    for (int i = -n; i <= n; ++i)
      for (int j = -n; j <= n; ++j) add(c + vec({r * i / n, r * j / n}));
    for (int a = 0; a < 8 * density; ++a) {
      const double angle = 2 * M_PI * a / (8 * density);
      add(c + vec({r * std::cos(angle), r * std::sin(angle)}));
    }
  }
  auto nearest = [&](const Eigen::VectorXd& lower, const Eigen::VectorXd& upper) {
    if ((lower.array() <= upper.array()).all()) add(c.cwiseMax(lower).cwiseMin(upper));
  };
  for (const Region& a : regions) {
    nearest(a.box.lower, a.box.upper);
    for (const Region& b : regions)
      nearest(a.box.lower.cwiseMax(b.box.lower), a.box.upper.cwiseMin(b.box.upper));
  }
  return {found.begin(), found.end()};
}

bool subset(const Letters& small, const Letters& big) {
  return std::includes(big.begin(), big.end(), small.begin(), small.end());
}

std::string show(const Letters& letters) {
  std::string s;
  for (auto l : letters) s += std::to_string(l) + " ";
  return s;
}

TEST(LetterAt, ClosedBoxes) {
  const auto regions = carpark_regions();
  EXPECT_EQ(letter_at(vec({4.999}), regions), 0u);
  EXPECT_EQ(letter_at(vec({5.0}), regions), 1u);
  EXPECT_EQ(letter_at(vec({5.5}), regions), 1u);
  EXPECT_EQ(letter_at(vec({6.0}), regions), 3u);
  EXPECT_EQ(letter_at(vec({10.0}), regions), 2u);
  EXPECT_EQ(letter_at(vec({10.001}), regions), 0u);
}

TEST(LettersInBall, RadiusZeroIsTheLetterOfTheCentre) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> coordinate(-1.0, 11.0);
  const auto carpark = carpark_regions();
  const std::vector<Region> plane = {region("a", vec({0, 0}), vec({2, 2})),
                                     region("b", vec({1, 1}), vec({3, 3})),
                                     region("c", vec({2, 0}), vec({4, 1}))};
  std::vector<Eigen::VectorXd> line_points = {vec({5}), vec({6}), vec({10}), vec({4.5})};
  std::vector<Eigen::VectorXd> plane_points = {vec({2, 2}), vec({1, 1}), vec({2, 1}),
                                               vec({3, 3}), vec({2, 0}), vec({4, 0.5})};
  for (int i = 0; i < 500; ++i) {
    line_points.push_back(vec({coordinate(rng)}));
    plane_points.push_back(vec({coordinate(rng) / 2.5, coordinate(rng) / 2.5}));
    // Lattice points land on boundaries and corners.
    plane_points.push_back(vec({std::round(coordinate(rng)) / 2, std::round(coordinate(rng)) / 2}));
  }
  for (const auto& y : line_points)
    EXPECT_EQ(letters_in_ball(y, 0.0, carpark), Letters{label(y, carpark)}) << y.transpose();
  for (const auto& y : plane_points)
    EXPECT_EQ(letters_in_ball(y, 0.0, plane), Letters{label(y, plane)}) << y.transpose();
}

TEST(LettersInBall, CarParkTouchingBoundaries) {
  const auto regions = carpark_regions();
  // [5, 6]: p1 and, at 6, p1 & p2 — no empty letter and no p2 alone.
  EXPECT_EQ(letters_in_ball(vec({5.5}), 0.5, regions), (Letters{1, 3}));
  // [4, 5]: touches p1 at 5 from outside.
  EXPECT_EQ(letters_in_ball(vec({4.5}), 0.5, regions), (Letters{0, 1}));
  // [6, 7] and [9.5, 10.5].
  EXPECT_EQ(letters_in_ball(vec({6.5}), 0.5, regions), (Letters{2, 3}));
  EXPECT_EQ(letters_in_ball(vec({10.0}), 0.5, regions), (Letters{0, 2}));
  EXPECT_EQ(letters_in_ball(vec({10.5}), 0.5, regions), (Letters{0, 2}));
  EXPECT_EQ(letters_in_ball(vec({11.0}), 0.5, regions), (Letters{0}));
  EXPECT_EQ(letters_in_ball(vec({8.0}), 0.5, regions), (Letters{2}));
  EXPECT_EQ(letters_in_ball(vec({3.0}), 0.5, regions), (Letters{0}));
  // The cell centres of SPEC §9 for both layers.
  for (double radius : {0.5, 0.1984})
    for (int i = 0; i < 200; ++i) {
      const Eigen::VectorXd y = vec({-9.95 + 0.1 * i});
      ASSERT_EQ(letters_in_ball(y, radius, regions), sampled_letters(y, radius, regions, 2000))
          << "centre " << y[0] << " radius " << radius;
    }
}

// Random boxes and balls on a lattice of step 1/8, where the arithmetic is exact.
std::vector<Region> random_boxes(std::mt19937& rng, int dim, int count, bool disjoint) {
  std::uniform_int_distribution<int> corner(0, 64), size(1, 24);
  std::vector<Region> regions;
  int attempts = 0;
  while (static_cast<int>(regions.size()) < count && ++attempts < 10000) {
    Eigen::VectorXd lower(dim), upper(dim);
    for (int d = 0; d < dim; ++d) {
      lower[d] = corner(rng) / 8.0;
      upper[d] = lower[d] + size(rng) / 8.0;
    }
    if (disjoint) {
      bool overlaps = false;
      for (const Region& r : regions)
        overlaps = overlaps || ((lower.array() <= r.box.upper.array()).all() &&
                                (r.box.lower.array() <= upper.array()).all());
      if (overlaps) continue;
    }
    regions.push_back(region(region_name(regions.size()), lower, upper));
  }
  return regions;
}

void random_ball_check(int dim, bool disjoint, int trials, std::uint32_t seed, int density) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> centre(-8, 100), radius(0, 24);
  int with_several = 0;
  for (int trial = 0; trial < trials; ++trial) {
    const auto regions = random_boxes(rng, dim, 1 + trial % 5, disjoint);
    Eigen::VectorXd c(dim);
    for (int d = 0; d < dim; ++d) c[d] = centre(rng) / 8.0;
    const double r = radius(rng) / 8.0;
    const Letters computed = letters_in_ball(c, r, regions);
    const Letters sampled = sampled_letters(c, r, regions, density);
    ASSERT_TRUE(subset(sampled, computed))
        << "sampled " << show(sampled) << "computed " << show(computed);
    ASSERT_TRUE(std::is_sorted(computed.begin(), computed.end()));
    if (disjoint) {
      ASSERT_EQ(computed, sampled) << "dim " << dim << " centre " << c.transpose() << " r " << r;
    }
    with_several += computed.size() > 1;
  }
  EXPECT_GT(with_several, trials / 5);  // the balls do meet several letters
}

TEST(LettersInBall, OneDimensionDisjointEqualsSampling) { random_ball_check(1, true, 3000, 11, 400); }
TEST(LettersInBall, OneDimensionOverlappingIsSound) { random_ball_check(1, false, 3000, 12, 400); }
TEST(LettersInBall, TwoDimensionsDisjointEqualsSampling) { random_ball_check(2, true, 800, 13, 240); }
TEST(LettersInBall, TwoDimensionsOverlappingIsSound) { random_ball_check(2, false, 800, 14, 240); }

TEST(LettersInBall, TwoDimensionsTouchingAndOverlapping) {
  // b touches a along x = 2; c overlaps b. Exact here (the arithmetic is exact).
  const std::vector<Region> regions = {region("a", vec({0, 0}), vec({2, 2})),
                                       region("b", vec({2, 0}), vec({4, 2})),
                                       region("c", vec({3, 1}), vec({5, 3}))};
  // The disc of radius 1 around (1, 1) is inscribed in a and touches b at (2, 1).
  EXPECT_EQ(letters_in_ball(vec({1, 1}), 1.0, regions), (Letters{1, 3}));
  // Around (2, 1): a on the left, b on the right, both on x = 2, and b & c at (3, 1) only.
  EXPECT_EQ(letters_in_ball(vec({2, 1}), 1.0, {regions[0], regions[1]}), (Letters{1, 2, 3}));
  EXPECT_EQ(letters_in_ball(vec({2, 1}), 1.0, regions), (Letters{1, 2, 3, 6}));
  // Tangent from outside at a single corner-free point: (3, 3) radius 1 touches b's top y = 2.
  EXPECT_EQ(letters_in_ball(vec({3, 3}), 1.0, {regions[1]}), (Letters{0, 1}));
  // Just short of touching.
  EXPECT_EQ(letters_in_ball(vec({3, 3.125}), 1.0, {regions[1]}), (Letters{0}));
  for (const auto& c : {vec({1, 1}), vec({2, 1}), vec({3.5, 1.5}), vec({3, 2}), vec({4, 3})})
    for (double r : {0.0, 0.5, 1.0, 1.5}) {
      const Letters computed = letters_in_ball(c, r, regions);
      const Letters sampled = sampled_letters(c, r, regions, 1200);
      EXPECT_EQ(computed, sampled) << c.transpose() << " r " << r;
    }
}

TEST(LettersInBall, ManyBoxesInFourDimensionsStaySound) {
  // 16 overlapping boxes around the centre in ℝ⁴: too many arrangement pieces,
  // so the subset over-approximation is used. It must still contain every
  // sampled letter, and radius 0 stays exact.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> offset(-0.9, 0.1), size(0.2, 1.2);
  std::vector<Region> regions;
  for (int k = 0; k < 16; ++k) {
    Eigen::VectorXd lower(4), upper(4);
    for (int d = 0; d < 4; ++d) {
      lower[d] = offset(rng);
      upper[d] = lower[d] + size(rng);
    }
    regions.push_back(region(region_name(k), lower, upper));
  }
  const Eigen::VectorXd c = Eigen::VectorXd::Zero(4);
  const double r = 0.6;
  const Letters computed = letters_in_ball(c, r, regions);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::set<std::uint32_t> sampled;
  for (int i = 0; i < 200000; ++i) {
    Eigen::VectorXd y(4);
    for (int d = 0; d < 4; ++d) y[d] = unit(rng);
    if (y.squaredNorm() > 1.0) continue;
    sampled.insert(label(c + r * y, regions));
  }
  EXPECT_TRUE(subset({sampled.begin(), sampled.end()}, computed));
  EXPECT_GT(sampled.size(), 20u);
  EXPECT_EQ(letters_in_ball(c, 0.0, regions), Letters{label(c, regions)});
}

TEST(LettersInBall, NoRegionsAndFarRegionsGiveTheEmptyLetter) {
  EXPECT_EQ(letters_in_ball(vec({0.0}), 3.0, {}), Letters{0});
  EXPECT_EQ(letters_in_ball(vec({0.0}), 3.0, carpark_regions()), Letters{0});
}

TEST(LettersInBall, BadInput) {
  const auto regions = carpark_regions();
  EXPECT_THROW(letters_in_ball(vec({0.0}), -1.0, regions), Error);
  EXPECT_THROW(letters_in_ball(vec({0.0}), std::nan(""), regions), Error);
  EXPECT_THROW(letters_in_ball(vec({0.0}), INFINITY, regions), Error);
  EXPECT_THROW(letters_in_ball(vec({0.0, 1.0}), 1.0, regions), Error);
  EXPECT_THROW(letter_at(vec({0.0, 1.0}), regions), Error);
  std::vector<Region> many;
  for (int k = 0; k < 17; ++k) many.push_back(region(region_name(k), vec({0}), vec({1})));
  EXPECT_THROW(letters_in_ball(vec({0.0}), 1.0, many), Error);
}

TEST(EpsilonSuccessors, CarParkMatchesLettersAndSampling) {
  const auto regions = carpark_regions();
  const Dfa dfa = build_dfa("!p2 U p1", {"p1", "p2"});  // 0 initial, 1 accepting, 2 sink
  Eigen::MatrixXd outputs(200, 1);
  for (int i = 0; i < 200; ++i) outputs(i, 0) = -9.95 + 0.1 * i;
  for (double radius : {0.0, 0.1984, 0.5}) {
    const EpsilonSuccessors successors = epsilon_successors(dfa, outputs, radius, regions);
    ASSERT_EQ(successors.num_states, 3);
    ASSERT_EQ(successors.offsets.size(), 200u * 3 + 1);
    ASSERT_EQ(successors.num_cells(), 200);
    for (int cell = 0; cell < 200; ++cell) {
      const Eigen::VectorXd y = outputs.row(cell).transpose();
      const Letters sampled = sampled_letters(y, radius, regions, 2000);
      for (int q = 0; q < 3; ++q) {
        const auto got = successors.at(cell, q);
        std::set<std::int32_t> expected;
        for (auto letter : sampled) expected.insert(dfa.next(q, letter));
        ASSERT_EQ(std::vector<std::int32_t>(got.begin(), got.end()),
                  std::vector<std::int32_t>(expected.begin(), expected.end()))
            << "cell " << cell << " q " << q << " radius " << radius;
      }
    }
    if (radius == 0.5) {
      // 5.45: ball [4.95, 5.95] has {} and {p1}: stay or accept.
      const auto a = successors.at(154, 0);
      EXPECT_EQ(std::vector<std::int32_t>(a.begin(), a.end()), (std::vector<std::int32_t>{0, 1}));
      // 5.55: ball [5.05, 6.05] has {p1}, {p1, p2} and {p2}: accept or sink.
      const auto b = successors.at(155, 0);
      EXPECT_EQ(std::vector<std::int32_t>(b.begin(), b.end()), (std::vector<std::int32_t>{1, 2}));
    }
  }
}

TEST(EpsilonSuccessors, TwoDimensionsAgainstLetters) {
  const std::vector<Region> regions = {region("a", vec({0, 0}), vec({2, 2})),
                                       region("b", vec({2, 0}), vec({4, 2}))};
  const Dfa dfa = build_dfa("F (a & X b)", {"a", "b"});
  Eigen::MatrixXd outputs(100, 2);
  for (int i = 0; i < 10; ++i)
    for (int j = 0; j < 10; ++j) outputs.row(i * 10 + j) << -0.75 + 0.5 * i, -0.75 + 0.5 * j;
  const EpsilonSuccessors successors = epsilon_successors(dfa, outputs, 0.3, regions);
  for (int cell = 0; cell < 100; ++cell) {
    const Letters letters = letters_in_ball(outputs.row(cell).transpose(), 0.3, regions);
    for (int q = 0; q < dfa.num_states; ++q) {
      std::set<std::int32_t> expected;
      for (auto letter : letters) expected.insert(dfa.next(q, letter));
      const auto got = successors.at(cell, q);
      ASSERT_EQ(std::vector<std::int32_t>(got.begin(), got.end()),
                std::vector<std::int32_t>(expected.begin(), expected.end()));
    }
  }
}

TEST(EpsilonSuccessors, BadInput) {
  const auto regions = carpark_regions();
  const Eigen::MatrixXd outputs = Eigen::MatrixXd::Zero(3, 1);
  EXPECT_THROW(epsilon_successors(build_dfa("p1", {"p1"}), outputs, 0.5, regions), Error);
  EXPECT_THROW(epsilon_successors(build_dfa("p1", {"p2", "p1"}), outputs, 0.5, regions), Error);
  const Dfa dfa = build_dfa("p1", {"p1", "p2"});
  EXPECT_THROW(epsilon_successors(dfa, Eigen::MatrixXd::Zero(3, 2), 0.5, regions), Error);
  EXPECT_THROW(epsilon_successors(dfa, outputs, -0.5, regions), Error);
  EXPECT_NO_THROW(epsilon_successors(dfa, Eigen::MatrixXd::Zero(0, 1), 0.5, regions));
}

}  // namespace
}  // namespace mlsr
