#include "common/epsilon_labels.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "common/error.hpp"

namespace mlsr {
namespace {

// Relative enlargement of the radius so that rounding in the distance
// computations can only add letters, never drop one.
constexpr double radius_margin = 1e-12;

// Beyond this many pieces of the box arrangement inside the ball's bounding box,
// letters_in_ball switches to the coarser subset over-approximation.
constexpr double max_arrangement_pieces = 65536.0;

// One piece of the 1-D arrangement of breakpoints in a dimension: a breakpoint
// or an open interval between neighbours. Box membership is constant on it
// (inside the ball's bounding interval).
struct Piece {
  double squared_distance = 0.0;  // from the centre's coordinate to the piece
  bool attained = true;           // the distance is attained inside the piece
  std::uint32_t members = 0;      // candidate boxes whose interval contains the piece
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

double squared_distance(const Eigen::VectorXd& p, const Box& box) {
  double s = 0.0;
  for (Eigen::Index d = 0; d < p.size(); ++d) {
    const double gap = p[d] < box.lower[d] ? box.lower[d] - p[d]
                       : p[d] > box.upper[d] ? p[d] - box.upper[d]
                                             : 0.0;
    s += gap * gap;
  }
  return s;
}

// Exact letters of the ball, by enumerating the pieces of the arrangement of
// the candidate boxes that meet the ball. Returns false when too many pieces.
bool arrangement_letters(const Eigen::VectorXd& c, double r, double r2,
                         const std::vector<Region>& regions, const std::vector<int>& candidates,
                         std::vector<std::uint32_t>& letters) {
  const Eigen::Index dim = c.size();
  std::vector<std::vector<Piece>> pieces(static_cast<std::size_t>(dim));
  double total = 1.0;
  for (Eigen::Index d = 0; d < dim; ++d) {
    const double window_low = c[d] - r, window_high = c[d] + r;
    std::vector<double> breaks;
    for (int k : candidates)
      for (double b : {regions[k].box.lower[d], regions[k].box.upper[d]})
        if (b >= window_low && b <= window_high) breaks.push_back(b);
    std::sort(breaks.begin(), breaks.end());
    breaks.erase(std::unique(breaks.begin(), breaks.end()), breaks.end());
    auto members = [&](auto&& contains) {
      std::uint32_t m = 0;
      for (int k : candidates)
        if (contains(regions[k].box.lower[d], regions[k].box.upper[d])) m |= 1U << k;
      return m;
    };
    std::vector<Piece>& out = pieces[static_cast<std::size_t>(d)];
    const double inf = std::numeric_limits<double>::infinity();
    // Open intervals (breaks[i-1], breaks[i]) for i = 0..size, ±∞ at the ends, and the points.
    for (std::size_t i = 0; i <= breaks.size(); ++i) {
      const double lo = i == 0 ? -inf : breaks[i - 1];
      const double hi = i == breaks.size() ? inf : breaks[i];
      Piece open;
      if (c[d] > lo && c[d] < hi) {
        open.members = members([&](double l, double u) { return l <= c[d] && c[d] <= u; });
      } else if (hi <= c[d]) {  // left of the centre: its points approach hi from below
        open.squared_distance = (c[d] - hi) * (c[d] - hi);
        open.attained = false;
        open.members = members([&](double l, double u) { return l < hi && hi <= u; });
      } else {  // right of the centre: its points approach lo from above
        open.squared_distance = (lo - c[d]) * (lo - c[d]);
        open.attained = false;
        open.members = members([&](double l, double u) { return l <= lo && lo < u; });
      }
      if (open.squared_distance < r2) out.push_back(open);
      if (i < breaks.size()) {
        const double b = breaks[i];
        Piece point;
        point.squared_distance = (c[d] - b) * (c[d] - b);
        point.members = members([&](double l, double u) { return l <= b && b <= u; });
        if (point.squared_distance <= r2) out.push_back(point);
      }
    }
    total *= static_cast<double>(out.size());
    if (total > max_arrangement_pieces) return false;
  }
  std::uint32_t all = 0;
  for (int k : candidates) all |= 1U << k;
  // Depth-first over dimensions; a product of pieces meets the closed ball iff
  // its distance is below r, or equal to r and attained.
  auto visit = [&](auto&& self, Eigen::Index d, double sum, bool attained,
                   std::uint32_t letter) -> void {
    if (sum > r2 || (sum >= r2 && !attained)) return;
    if (d == dim) {
      letters.push_back(letter);
      return;
    }
    for (const Piece& p : pieces[static_cast<std::size_t>(d)])
      self(self, d + 1, sum + p.squared_distance, attained && p.attained, letter & p.members);
  };
  visit(visit, 0, 0.0, true, all);
  return true;
}

// Sound over-approximation: every subset S of the candidates whose boxes'
// intersection meets the ball, unless that part of the ball provably lies in
// another candidate box (then every point there has that letter bit too).
void subset_letters(const Eigen::VectorXd& c, double r, double r2,
                    const std::vector<Region>& regions, const std::vector<int>& candidates,
                    std::vector<std::uint32_t>& letters) {
  Box ball_bounds{(c.array() - r).matrix(), (c.array() + r).matrix()};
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
      Box narrower{meet.lower.cwiseMax(box.lower), meet.upper.cwiseMin(box.upper)};
      if ((narrower.lower.array() > narrower.upper.array()).any()) continue;
      if (squared_distance(c, narrower) > r2) continue;
      self(self, i + 1, letter | (1U << candidates[i]), narrower);
    }
  };
  visit(visit, 0, 0U, ball_bounds);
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
  const double r = radius * (1.0 + radius_margin);
  const double r2 = r * r;
  std::vector<int> candidates;
  for (std::size_t k = 0; k < regions.size(); ++k)
    if (squared_distance(center, regions[k].box) <= r2) candidates.push_back(static_cast<int>(k));
  std::vector<std::uint32_t> letters;
  if (candidates.empty()) return {0U};
  if (!arrangement_letters(center, r, r2, regions, candidates, letters)) {
    letters.clear();
    subset_letters(center, r, r2, regions, candidates, letters);
  }
  std::sort(letters.begin(), letters.end());
  letters.erase(std::unique(letters.begin(), letters.end()), letters.end());
  return letters;
}

EpsilonSuccessors epsilon_successors(const Dfa& dfa, const Eigen::MatrixXd& outputs, double radius,
                                     const std::vector<Region>& regions) {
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
  // Per cell: the successor lists of all states, concatenated, and their lengths.
  std::vector<std::vector<std::int32_t>> per_cell(static_cast<std::size_t>(cells));
  std::vector<std::int32_t> counts(static_cast<std::size_t>(cells) * q_count);
#pragma omp parallel for schedule(dynamic, 64)
  for (std::int64_t cell = 0; cell < cells; ++cell) {
    const Eigen::VectorXd y = outputs.row(cell).transpose();
    const std::vector<std::uint32_t> letters = letters_in_ball(y, radius, regions);
    std::vector<std::int32_t>& list = per_cell[static_cast<std::size_t>(cell)];
    for (int q = 0; q < q_count; ++q) {
      const std::size_t begin = list.size();
      for (std::uint32_t letter : letters) list.push_back(dfa.next(q, letter));
      std::sort(list.begin() + static_cast<std::ptrdiff_t>(begin), list.end());
      list.erase(std::unique(list.begin() + static_cast<std::ptrdiff_t>(begin), list.end()),
                 list.end());
      counts[static_cast<std::size_t>(cell) * q_count + q] =
          static_cast<std::int32_t>(list.size() - begin);
    }
  }
  EpsilonSuccessors result;
  result.num_states = q_count;
  result.offsets.resize(counts.size() + 1);
  result.offsets[0] = 0;
  for (std::size_t i = 0; i < counts.size(); ++i) result.offsets[i + 1] = result.offsets[i] + counts[i];
  result.states.reserve(static_cast<std::size_t>(result.offsets.back()));
  for (const auto& list : per_cell) result.states.insert(result.states.end(), list.begin(), list.end());
  return result;
}

}  // namespace mlsr
