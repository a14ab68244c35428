#include "common/logic/epsilon_labels.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "common/core/error.hpp"
#include "common/core/thread_count.hpp"

namespace mlsr {
namespace {

// Distances are compared exactly when the floating-point arithmetic happens to be
// exact (round numbers: a ball of radius 0.5 around 5.5 ends exactly at 6), and
// otherwise with this relative enlargement of r², so that rounding can only add
// letters, never drop one.
constexpr double rounding_margin = 1e-12;

// Beyond this many pieces of the box arrangement inside the ball's bounding box,
// letters_in_ball switches to the coarser subset over-approximation.
constexpr double max_arrangement_pieces = 65536.0;

// A squared distance, and whether it was computed without rounding.
struct Squared {
  double value = 0.0;
  bool exact = true;
};

// Error-free transformation of a + b (Knuth's TwoSum): the rounding error.
double sum_error(double a, double b, double sum) {
  const double b_virtual = sum - a;
  const double a_virtual = sum - b_virtual;
  return (a - a_virtual) + (b - b_virtual);
}

Squared squared_difference(double a, double b) {
  const double d = a - b;
  const double square = d * d;
  return {square, sum_error(a, -b, d) == 0.0 && std::fma(d, d, -square) == 0.0};
}

Squared operator+(Squared x, Squared y) {
  const double sum = x.value + y.value;
  return {sum, x.exact && y.exact && sum_error(x.value, y.value, sum) == 0.0};
}

// Is a squared distance within the radius? `strict` when the distance is an
// infimum that the set does not attain.
bool within(Squared distance, Squared radius, bool strict) {
  if (distance.exact && radius.exact)
    return strict ? distance.value < radius.value : distance.value <= radius.value;
  return distance.value <= radius.value * (1.0 + rounding_margin);
}

// One piece of the 1-D arrangement of breakpoints in a dimension: a breakpoint
// or an open interval between neighbours. Box membership is constant on it
// (inside the ball's bounding interval).
struct Piece {
  Squared squared_distance;   // from the centre's coordinate to the piece
  bool attained = true;       // the distance is attained inside the piece
  std::uint32_t members = 0;  // candidate boxes whose interval contains the piece
};

void check_regions(const std::vector<Region>& regions, Eigen::Index dim, const char* where) {
  if (static_cast<int>(regions.size()) > max_atoms)
    throw Error(std::string(where) + ": " + std::to_string(regions.size()) +
                " regions, at most " + std::to_string(max_atoms) + " are supported");
  for (const Region& region : regions)
    if (region.box.lower.size() != dim || region.box.upper.size() != dim)
      throw Error(std::string(where) + ": region '" + region.name + "' has dimension " +
                  std::to_string(region.box.lower.size()) + ", the output space has " +
                  std::to_string(dim));
}

Squared squared_distance(const Eigen::VectorXd& p, const Box& box) {
  Squared s;
  for (Eigen::Index d = 0; d < p.size(); ++d) {
    const double nearest = std::clamp(p[d], box.lower[d], box.upper[d]);
    s = s + squared_difference(p[d], nearest);
  }
  return s;
}

// Exact letters of the ball, by enumerating the pieces of the arrangement of
// the candidate boxes that meet the ball. Returns false when there are too many pieces.
// The output set around c: the ball of squared radius r2 (box_radii empty), or the box of
// squared radii box_radii[d] per dimension.
struct Window {
  Squared r2;
  std::vector<Squared> box_radii;
  bool is_box() const { return !box_radii.empty(); }
  Squared radius2(Eigen::Index d) const { return is_box() ? box_radii[static_cast<std::size_t>(d)] : r2; }
};

// Does the closed output set meet `box` (the nearest point per dimension)?
bool meets(const Eigen::VectorXd& c, const Window& window, const Box& box) {
  if (!window.is_box()) return within(squared_distance(c, box), window.r2, false);
  for (Eigen::Index d = 0; d < c.size(); ++d)
    if (!within(squared_difference(c[d], std::clamp(c[d], box.lower[d], box.upper[d])), window.radius2(d), false)) return false;
  return true;
}

bool arrangement_letters(const Eigen::VectorXd& c, const Window& window,
                         const std::vector<Region>& regions, const std::vector<int>& candidates,
                         std::vector<std::uint32_t>& letters) {
  const Eigen::Index dim = c.size();
  std::vector<std::vector<Piece>> pieces(static_cast<std::size_t>(dim));
  double total = 1.0;
  for (Eigen::Index d = 0; d < dim; ++d) {
    const Squared r2 = window.radius2(d);
    // Breakpoints farther than r cannot change membership inside the ball.
    std::vector<double> breaks;
    for (int k : candidates)
      for (double b : {regions[k].box.lower[d], regions[k].box.upper[d]})
        if (within(squared_difference(c[d], b), r2, false)) breaks.push_back(b);
    std::sort(breaks.begin(), breaks.end());
    breaks.erase(std::unique(breaks.begin(), breaks.end()), breaks.end());
    auto members = [&](auto&& contains) {
      std::uint32_t m = 0;
      for (int k : candidates)
        if (contains(regions[k].box.lower[d], regions[k].box.upper[d])) m |= 1U << k;
      return m;
    };
    std::vector<Piece>& out = pieces[static_cast<std::size_t>(d)];
    auto keep = [&](const Piece& piece) {
      if (within(piece.squared_distance, r2, !piece.attained)) out.push_back(piece);
    };
    const double inf = std::numeric_limits<double>::infinity();
    // Open intervals (breaks[i-1], breaks[i]) for i = 0..size, ±∞ at the ends,
    // and the breakpoints themselves.
    for (std::size_t i = 0; i <= breaks.size(); ++i) {
      const double lo = i == 0 ? -inf : breaks[i - 1];
      const double hi = i == breaks.size() ? inf : breaks[i];
      Piece open;
      if (c[d] > lo && c[d] < hi) {  // holds the centre: distance 0, attained
        open.members = members([&](double l, double u) { return l <= c[d] && c[d] <= u; });
      } else if (hi <= c[d]) {  // left of the centre: its points approach hi from below
        open.squared_distance = squared_difference(c[d], hi);
        open.attained = false;
        open.members = members([&](double l, double u) { return l < hi && hi <= u; });
      } else {  // right of the centre: its points approach lo from above
        open.squared_distance = squared_difference(lo, c[d]);
        open.attained = false;
        open.members = members([&](double l, double u) { return l <= lo && lo < u; });
      }
      keep(open);
      if (i < breaks.size()) {
        const double b = breaks[i];
        Piece point;
        point.squared_distance = squared_difference(c[d], b);
        point.members = members([&](double l, double u) { return l <= b && b <= u; });
        keep(point);
      }
    }
    total *= static_cast<double>(out.size());
    if (total > max_arrangement_pieces) return false;
  }
  std::uint32_t all = 0;
  for (int k : candidates) all |= 1U << k;
  // Depth-first over dimensions; a product of pieces meets the closed ball iff
  // its distance is below r, or equal to r and attained in every dimension. It meets
  // the box iff each piece meets its dimension's interval (kept above).
  auto visit = [&](auto&& self, Eigen::Index d, Squared sum, bool attained,
                   std::uint32_t letter) -> void {
    if (!window.is_box() && !within(sum, window.r2, !attained)) return;
    if (d == dim) {
      letters.push_back(letter);
      return;
    }
    for (const Piece& p : pieces[static_cast<std::size_t>(d)])
      self(self, d + 1, sum + p.squared_distance, attained && p.attained, letter & p.members);
  };
  visit(visit, 0, Squared{}, true, all);
  return true;
}

// Sound over-approximation: every subset S of the candidates whose boxes'
// intersection meets the ball, unless that part of the ball provably lies in
// another candidate box (then every point there has that letter bit too).
void subset_letters(const Eigen::VectorXd& c, const Eigen::VectorXd& half_widths, const Window& window,
                    const std::vector<Region>& regions, const std::vector<int>& candidates,
                    std::vector<std::uint32_t>& letters) {
  // The output set's bounding box, rounded outwards.
  Box ball_bounds{c, c};
  for (Eigen::Index d = 0; d < c.size(); ++d) {
    ball_bounds.lower[d] = std::nextafter(c[d] - half_widths[d], -std::numeric_limits<double>::infinity());
    ball_bounds.upper[d] = std::nextafter(c[d] + half_widths[d], std::numeric_limits<double>::infinity());
  }
  auto visit = [&](auto&& self, std::size_t next, std::uint32_t letter, const Box& meet) -> void {
    // `meet` = intersection of the boxes in `letter`, clipped to the ball's bounding box.
    bool covered = false;
    for (int k : candidates) {
      if ((letter >> k) & 1U) continue;
      const Box& other = regions[k].box;
      if ((meet.lower.array() >= other.lower.array()).all() &&
          (meet.upper.array() <= other.upper.array()).all()) {
        covered = true;
        break;
      }
    }
    if (!covered) letters.push_back(letter);
    for (std::size_t i = next; i < candidates.size(); ++i) {
      const Box& box = regions[candidates[i]].box;
      const Box narrower{meet.lower.cwiseMax(box.lower), meet.upper.cwiseMin(box.upper)};
      if ((narrower.lower.array() > narrower.upper.array()).any()) continue;
      if (!meets(c, window, narrower)) continue;
      self(self, i + 1, letter | (1U << candidates[i]), narrower);
    }
  };
  visit(visit, 0, 0U, ball_bounds);
}

// The letters of the output set (ball or box) around center; half_widths bound it generously.
std::vector<std::uint32_t> letters_in_window(const Eigen::VectorXd& center, const Eigen::VectorXd& half_widths,
                                             const Window& window, const std::vector<Region>& regions) {
  std::vector<int> candidates;
  for (std::size_t k = 0; k < regions.size(); ++k)
    if (meets(center, window, regions[k].box)) candidates.push_back(static_cast<int>(k));
  if (candidates.empty()) return {0U};
  std::vector<std::uint32_t> letters;
  if (!arrangement_letters(center, window, regions, candidates, letters)) {
    letters.clear();
    subset_letters(center, half_widths, window, regions, candidates, letters);
  }
  std::sort(letters.begin(), letters.end());
  letters.erase(std::unique(letters.begin(), letters.end()), letters.end());
  return letters;
}

}  // namespace

std::uint32_t letter_at(const Eigen::VectorXd& y, const std::vector<Region>& regions) {
  check_regions(regions, y.size(), "letter_at");
  std::uint32_t letter = 0;
  for (std::size_t k = 0; k < regions.size(); ++k)
    if (regions[k].box.contains(y)) letter |= 1U << k;
  return letter;
}

std::vector<std::uint32_t> letters_in_ball(const Eigen::VectorXd& center, double radius,
                                           const std::vector<Region>& regions) {
  check_regions(regions, center.size(), "letters_in_ball");
  if (!(radius >= 0.0) || !std::isfinite(radius))
    throw Error("letters_in_ball: radius must be finite and ≥ 0, got " + std::to_string(radius));
  Window window;
  window.r2 = squared_difference(radius, 0.0);
  // half-width of a generous bounding box
  return letters_in_window(center, Eigen::VectorXd::Constant(center.size(), radius * (1.0 + 1e-9)), window, regions);
}

std::vector<std::uint32_t> letters_in_box(const Eigen::VectorXd& center, const Eigen::VectorXd& radii,
                                          const std::vector<Region>& regions) {
  check_regions(regions, center.size(), "letters_in_box");
  if (radii.size() != center.size() || !radii.allFinite() || !(radii.array() >= 0.0).all())
    throw Error("letters_in_box: the radii must be finite, ≥ 0 and one per output dimension");
  Window window;
  for (Eigen::Index d = 0; d < radii.size(); ++d) window.box_radii.push_back(squared_difference(radii[d], 0.0));
  return letters_in_window(center, radii * (1.0 + 1e-9), window, regions);
}

std::vector<std::uint32_t> letters_in_output_set(const Eigen::VectorXd& center, const OutputSet& set,
                                                 const std::vector<Region>& regions) {
  return set.is_box ? letters_in_box(center, set.radii, regions) : letters_in_ball(center, set.radius, regions);
}

EpsilonSuccessors epsilon_successors(const Dfa& dfa, const Eigen::MatrixXd& outputs, double radius,
                                     const std::vector<Region>& regions, int threads) {
  OutputSet ball;
  ball.radius = radius;
  return epsilon_successors(dfa, outputs, ball, regions, threads);
}

EpsilonSuccessors epsilon_successors(const Dfa& dfa, const Eigen::MatrixXd& outputs, const OutputSet& set,
                                     const std::vector<Region>& regions, int threads) {
  if (set.is_box && (set.radii.size() != outputs.cols() || !set.radii.allFinite() || !(set.radii.array() >= 0.0).all()))
    throw Error("epsilon_successors: the output box needs " + std::to_string(outputs.cols()) +
                " finite radii ≥ 0, got " + std::to_string(set.radii.size()));
  const double radius = set.is_box ? 0.0 : set.radius;
  check_regions(regions, outputs.cols(), "epsilon_successors");
  if (dfa.ap.size() != regions.size())
    throw Error("epsilon_successors: the DFA has " + std::to_string(dfa.ap.size()) +
                " atomic propositions but there are " + std::to_string(regions.size()) + " regions");
  for (std::size_t k = 0; k < regions.size(); ++k)
    if (dfa.ap[k] != regions[k].name)
      throw Error("epsilon_successors: DFA atom " + std::to_string(k) + " is '" + dfa.ap[k] +
                  "' but region " + std::to_string(k) + " is '" + regions[k].name + "'");
  if (!(radius >= 0.0) || !std::isfinite(radius))
    throw Error("epsilon_successors: radius must be finite and ≥ 0, got " + std::to_string(radius));

  const std::int64_t cells = outputs.rows();
  const int q_count = dfa.num_states;
  EpsilonSuccessors result;
  result.num_states = q_count;
  result.offsets.assign(static_cast<std::size_t>(cells) * q_count + 1, 0);
  // Two passes over the cells, the letters computed in each: the first counts the successors
  // of every (cell, q) into offsets, the second writes them in place. No per-cell list outlives
  // its cell, so the construction leaves no freed heap behind that the DP's memory check would
  // have to count (a list per cell, freed at the end, stayed resident: 50–90 bytes per cell).
  auto successors_of = [&](int q, const std::vector<std::uint32_t>& letters, std::vector<std::int32_t>& list) {
    list.clear();
    for (std::uint32_t letter : letters) list.push_back(dfa.next(q, letter));
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
  };
  // One pass: `use(i, list)` for every (cell, q), i = cell·Q + q, with its sorted successors.
  auto each_successor_list = [&](auto&& use) {
#pragma omp parallel num_threads(thread_count(threads)) if (cells >= 1024)
    {
      std::vector<std::int32_t> list;  // one per thread, reused
#pragma omp for schedule(dynamic, 64)
      for (std::int64_t cell = 0; cell < cells; ++cell) {
        const std::vector<std::uint32_t> letters = letters_in_output_set(outputs.row(cell).transpose(), set, regions);
        for (int q = 0; q < q_count; ++q) {
          successors_of(q, letters, list);
          use(static_cast<std::size_t>(cell) * q_count + q, list);
        }
      }
    }
  };
  each_successor_list([&](std::size_t i, const std::vector<std::int32_t>& list) {
    result.offsets[i + 1] = static_cast<std::int64_t>(list.size());
  });
  for (std::size_t i = 1; i < result.offsets.size(); ++i) result.offsets[i] += result.offsets[i - 1];
  result.states.resize(static_cast<std::size_t>(result.offsets.back()));
  each_successor_list([&](std::size_t i, const std::vector<std::int32_t>& list) {
    std::copy(list.begin(), list.end(), result.states.begin() + result.offsets[i]);
  });
  return result;
}

}  // namespace mlsr
